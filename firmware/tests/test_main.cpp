// Host unit tests of the rig firmware logic.  Usage: firmware_tests VECTORS_DIR
#include <cstring>
#include <sstream>
#include <string>

#include "../src/led_clock.h"
#include "../src/trigger.h"
#include "check.h"
#include "rig_harness.h"

int g_failures = 0;
int g_checks = 0;
using namespace rig;

static void test_vectors(const std::string& dir) {
  int n = 0;
  for (const char* name : {"/cobs_crc.json", "/frames.json"}) {
    for (auto& v : read_vectors(dir + name)) {
      ++n;
      if (v["kind"] == "crc") {
        auto d = unhex(v["data"]);
        CHECK_EQ(crc16_ccitt(d.data(), d.size()), uint16_t(std::stoi(v["crc"], nullptr, 16)));
      } else if (v["kind"] == "cobs") {
        auto d = unhex(v["decoded"]), e = unhex(v["encoded"]);
        std::vector<uint8_t> out(d.size() + d.size() / 254 + 2);
        size_t m = cobs_encode(d.data(), d.size(), out.data());
        CHECK(std::vector<uint8_t>(out.begin(), out.begin() + long(m)) == e);
        std::vector<uint8_t> back(300);
        int k = cobs_decode(e.data(), e.size(), back.data(), back.size());
        CHECK(k == int(d.size()) && std::memcmp(back.data(), d.data(), d.size()) == 0);
      } else if (v["kind"] == "frame") {
        auto wire = unhex(v["wire"]), payload = unhex(v["payload"]);
        uint8_t out[kMaxEncoded];
        size_t m = encode_frame(uint8_t(std::stoi(v["type"], nullptr, 16)),
                                uint8_t(std::stoi(v["seq"], nullptr, 16)), payload.data(), payload.size(),
                                out, sizeof(out));
        CHECK(std::vector<uint8_t>(out, out + m) == wire);
        FrameReader r;
        bool done = false;
        for (uint8_t b : wire) done = r.feed(b);
        CHECK(done && r.error() == FrameError::None);
        CHECK(r.frame().len == payload.size() &&
              (payload.empty() || std::memcmp(r.frame().payload, payload.data(), payload.size()) == 0));
      } else if (v["kind"] == "bad") {
        auto wire = unhex(v["wire"]);
        FrameReader r;
        bool done = false;
        for (uint8_t b : wire) done = r.feed(b);
        CHECK(done);
        CHECK_EQ(int(r.error()), std::stoi(v["error"]));
      }
    }
  }
  CHECK(n >= 11);
  std::printf("vectors: %d checked\n", n);
}

static void arm(RigHarness& h) { CHECK_EQ(h.cmd(kArm)[0], kOk); }

static std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> out;
  std::stringstream in(s);
  std::string item;
  while (std::getline(in, item, sep))
    if (!item.empty()) out.push_back(item);
  return out;
}

// segments.json: every step time the executor makes for an APPEND equals the Python expansion's,
// and refused segments get the same result code and index.
static void test_segment_vectors(const std::string& dir) {
  int played = 0, refused = 0;
  for (auto& v : read_vectors(dir + "/segments.json")) {
    RigHarness h;
    arm(h);
    CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
    CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 10000000))[0], kOk);
    CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMinSteps, -10000000))[0], kOk);
    CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgMaxStepRateHz, std::stoi(v["max_step_rate_hz"])))[0], kOk);
    if (v["kind"] == "refuse") {
      auto r = h.cmd(kAppend, unhex(v["wire"]));
      CHECK_EQ(int(r[0]), std::stoi(v["result"]));
      CHECK_EQ(int(r[3]), std::stoi(v["first_bad"]));
      CHECK_EQ(h.ctl.executor().queued(), size_t(0));
      ++refused;
      continue;
    }
    for (const std::string& w : split(v["wire"], ' ')) CHECK_EQ(h.cmd(kAppend, unhex(w))[0], kOk);
    CHECK_EQ(h.cmd(kEnd)[0], kOk);
    const uint64_t t0 = h.now;
    CHECK_EQ(h.cmd(kStart)[0], kOk);
    std::vector<uint64_t> want;
    for (const std::string& t : split(v["times"], ',')) want.push_back(std::stoull(t));
    const std::string dirs = v["dirs"];
    h.run_until(t0 + (want.empty() ? 0 : want.back()) + 100000);
    CHECK_EQ(h.hal.steps.size(), want.size());
    bool same = h.hal.steps.size() == want.size() && dirs.size() == want.size();
    for (size_t i = 0; same && i < want.size(); ++i)
      same = h.hal.steps[i].t_us - t0 == want[i] && h.hal.steps[i].positive == (dirs[i] == '+');
    if (!same) std::printf("segment vector '%s' differs\n", v["name"].c_str());
    CHECK(same);
    ++played;
  }
  CHECK(played >= 5 && refused >= 10);
  std::printf("segment vectors: %d played, %d refused\n", played, refused);
}

static void test_schedule_timing() {
  RigHarness h;
  arm(h);
  h.run_until(1000);
  std::vector<Segment> s = {P(3, 1, 1000), P(0, 1, 5000), P(2, 0, 333), P(1, 1, 70001)};
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs(s))[0], kOk);
  CHECK_EQ(h.cmd(kEnd)[0], kOk);
  auto r = h.cmd(kStart);
  CHECK_EQ(r[0], kOk);
  const uint64_t t0 = 1000;
  h.run_until(200000);
  const uint64_t want[] = {t0 + 1000, t0 + 2000, t0 + 3000, t0 + 8333, t0 + 8666, t0 + 78667};
  CHECK_EQ(h.hal.steps.size(), size_t(6));
  for (size_t i = 0; i < 6 && i < h.hal.steps.size(); ++i) CHECK_EQ(h.hal.steps[i].t_us, want[i]);
  CHECK(!h.hal.steps[3].positive && h.hal.steps[5].positive);
  CHECK_EQ(h.ctl.executor().position(), 2);
  bool done = false;
  for (auto& f : h.frames()) done |= f.type == kEvtRunDone;
  CHECK(done);
}

static void test_limits_rejected_before_queueing() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgMaxStepRateHz, 10000))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 100))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMinSteps, -100))[0], kOk);
  auto r = h.cmd(kAppend, RigHarness::segs({P(10, 1, 200), P(5, 1, 99)}));  // 10 kHz max: 99 us too fast
  CHECK_EQ(r[0], kRateLimit);
  CHECK_EQ(r[3], 1);
  r = h.cmd(kAppend, RigHarness::segs({P(60, 1, 200), P(41, 1, 200)}));  // ends at 101 > 100
  CHECK_EQ(r[0], kTravelLimit);
  CHECK_EQ(h.ctl.executor().queued(), size_t(0));
  CHECK_EQ(h.cmd(kStart)[0], kQueueEmpty);
  h.run_until(100000);
  CHECK(h.hal.steps.empty());
  // Busy: config refused while moving.
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({P(50, 1, 200)}))[0], kOk);
  CHECK_EQ(h.cmd(kEnd)[0], kOk);
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 5000))[0], kBusy);
}

static int32_t get_cfg(RigHarness& h, uint8_t key) {
  auto r = h.cmd(kGetConfig, {key});
  CHECK_EQ(r[0], kOk);
  return int32_t(uint32_t(r[1]) | uint32_t(r[2]) << 8 | uint32_t(r[3]) << 16 | uint32_t(r[4]) << 24);
}

static void test_board_step_ceiling() {
  RigHarness none;  // a port without a ceiling reports 0 and takes any positive rate
  CHECK_EQ(get_cfg(none, kCfgBoardMaxStepRateHz), 0);
  CHECK_EQ(none.cmd(kSetConfig, RigHarness::cfg(kCfgMaxStepRateHz, 200000))[0], kOk);
  RigHarness h;
  h.ctl.set_board_step_ceiling(15000);
  CHECK_EQ(get_cfg(h, kCfgBoardMaxStepRateHz), 15000);
  CHECK_EQ(get_cfg(h, kCfgMaxStepRateHz), 15000);  // the 50 kHz default is lowered to the ceiling
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgMaxStepRateHz, 15001))[0], kRateLimit);
  CHECK_EQ(get_cfg(h, kCfgMaxStepRateHz), 15000);  // refused: unchanged
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgMaxStepRateHz, 10000))[0], kOk);
  CHECK_EQ(get_cfg(h, kCfgMaxStepRateHz), 10000);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgBoardMaxStepRateHz, 50000))[0], kBadValue);  // read-only
  CHECK_EQ(get_cfg(h, kCfgBoardMaxStepRateHz), 15000);
  arm(h);
  auto r = h.cmd(kAppend, RigHarness::segs({P(10, 1, 99)}));  // 10.1 kHz over the 10 kHz limit now set
  CHECK_EQ(r[0], kRateLimit);
}

static void test_bad_frames_never_execute() {
  RigHarness h;
  arm(h);
  auto good_append = h.wire(kAppend, RigHarness::segs({P(10, 1, 100)}));
  auto bad = good_append;
  bad[5] ^= 0x10;  // corrupted payload byte: CRC fails
  h.feed(bad);
  auto trunc = std::vector<uint8_t>(good_append.begin(), good_append.begin() + 6);
  trunc.push_back(0);
  h.feed(trunc);
  auto start = h.wire(kStart, {});
  auto bad_start = start;
  bad_start[bad_start.size() - 2] ^= 0x40;  // CRC byte corrupted
  h.feed(bad_start);
  std::vector<uint8_t> noise(400, 0x55);  // overlong garbage, then delimiter
  noise.push_back(0);
  h.feed(noise);
  h.run_until(1000000);
  CHECK(h.hal.steps.empty());
  CHECK_EQ(h.ctl.executor().queued(), size_t(0));
  CHECK_EQ(h.ctl.bad_frames(), 4u);
  int reports = 0;
  for (auto& f : h.frames()) reports += f.type == kEvtBadFrame;
  CHECK_EQ(reports, 4);
  // Wrong protocol version is rejected too.
  uint8_t raw[8] = {1, kStart, 9, 0, 0};  // a protocol v1 host
  uint16_t c = crc16_ccitt(raw, 3);
  raw[3] = uint8_t(c >> 8);
  raw[4] = uint8_t(c);
  uint8_t enc[16];
  size_t m = cobs_encode(raw, 5, enc);
  enc[m++] = 0;
  h.feed(std::vector<uint8_t>(enc, enc + m));
  CHECK_EQ(h.ctl.bad_frames(), 5u);
  // Unknown command: answered with a result code.
  CHECK_EQ(h.cmd(0x7E)[0], kUnknownCmd);
  CHECK_EQ(h.cmd(kHeartbeat, {1})[0], kBadLength);
}

static void test_estop() {
  RigHarness h;
  arm(h);
  std::vector<Segment> s(kSegmentsPerAppend, P(1000, 1, 100));
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 100000))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs(s))[0], kOk);
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  h.run_until(50000);
  const size_t n = h.hal.steps.size();
  CHECK_EQ(n, size_t(500));
  h.hal.estop = true;
  h.ctl.service(h.now);  // on a board: the e-stop input interrupt
  h.run_until(500000);
  CHECK_EQ(h.hal.steps.size(), n);
  CHECK_EQ(h.ctl.fault(), kFaultEstop);
  CHECK_EQ(h.cmd(kArm)[0], kEstopActive);
  CHECK_EQ(h.cmd(kStart)[0], kNotArmed);
  h.hal.estop = false;
  CHECK_EQ(h.cmd(kArm)[0], kOk);
  CHECK_EQ(h.cmd(kStart)[0], kQueueEmpty);  // the queue was dropped
  // Software e-stop command.
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({P(1000, 1, 100)}))[0], kOk);
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  h.run_until(h.now + 10000);
  CHECK_EQ(h.cmd(kEstop)[0], kOk);
  const size_t m = h.hal.steps.size();
  h.run_until(h.now + 500000);
  CHECK_EQ(h.hal.steps.size(), m);
  CHECK(!h.ctl.armed());
}

static void test_watchdog() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 100000))[0], kOk);
  std::vector<Segment> s(kSegmentsPerAppend, P(1000, 1, 100));  // 1.8 s of motion
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs(s))[0], kOk);
  const uint64_t t_start = h.now;
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  for (int i = 1; i <= 10; ++i) {  // heartbeats every 100 ms keep it going
    h.run_until(t_start + uint64_t(i) * 100000);
    CHECK_EQ(h.cmd(kHeartbeat)[0], kOk);
  }
  CHECK(h.ctl.executor().moving());
  const uint64_t last_hb = h.now;
  h.run_until(last_hb + 1000000);  // host goes quiet
  CHECK(!h.ctl.executor().moving());
  CHECK_EQ(h.ctl.fault(), kFaultWatchdog);
  CHECK(h.hal.steps.back().t_us <= last_hb + 250000);
  CHECK(h.hal.steps.back().t_us >= last_hb + 249000);
  bool reported = false;
  for (auto& f : h.frames()) reported |= f.type == kEvtFault && f.payload[0] == kFaultWatchdog;
  CHECK(reported);
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({P(10, 1, 100)}))[0], kNotArmed);  // until re-armed
  CHECK_EQ(h.cmd(kArm)[0], kOk);
}

static void test_underrun_and_travel_fault() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({P(10, 1, 100)}))[0], kOk);  // no END: underrun
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  h.run_until(h.now + 5000);
  CHECK_EQ(h.ctl.fault(), kFaultUnderrun);
  CHECK_EQ(h.hal.steps.size(), size_t(10));
}

static void test_homing() {
  RigHarness h;
  h.hal.switch_at = -1234;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgHomingBackoffSteps, 100))[0], kOk);
  CHECK_EQ(h.cmd(kHome)[0], kOk);
  h.run_until(h.now + 2000000);
  CHECK(h.ctl.executor().homed());
  CHECK_EQ(h.ctl.executor().position(), 0);
  CHECK_EQ(h.hal.physical, -1234 + 100);
  bool done = false;
  for (auto& f : h.frames()) done |= f.type == kEvtHomeDone;
  CHECK(done);
  // No switch within the allowed travel: homing fault, no endless motion.
  RigHarness g;
  arm(g);
  CHECK_EQ(g.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  CHECK_EQ(g.cmd(kSetConfig, RigHarness::cfg(kCfgHomingMaxSteps, 500))[0], kOk);
  CHECK_EQ(g.cmd(kHome)[0], kOk);
  g.run_until(g.now + 2000000);
  CHECK_EQ(g.ctl.fault(), kFaultHoming);
  CHECK_EQ(g.hal.steps.size(), size_t(500));
}

static void test_trigger_eq_2_12() {
  TriggerTiming t;
  CHECK_EQ(compute_trigger(16000000, 125000, 1000, t), kOk);  // 125 fps, 1 ms pulse
  CHECK_EQ(uint64_t(t.psc + 1) * (t.arr + 1), uint64_t(128000));
  CHECK_EQ(t.psc, 1u);
  CHECK_EQ(t.actual_millihz, uint64_t(125000));
  CHECK_EQ(t.width_ticks, 8000u);
  CHECK_EQ(compute_trigger(16000000, 60000, 500, t), kOk);  // 60 fps: closest achievable
  const double f = 16e6 / (double(t.psc + 1) * double(t.arr + 1));
  CHECK(f > 59.9999 && f < 60.0001);
  CHECK_EQ(compute_trigger(16000000, 125000, 9000, t), kBadValue);  // pulse longer than the period
  // Started on the same tick as the wavemaker; pulses counted.
  RigHarness h;
  arm(h);
  std::vector<uint8_t> p(13, 0);
  put_u32(p.data(), 125000);
  put_u32(p.data() + 4, 1000);
  p[8] = Trigger::kWithStart;
  CHECK_EQ(h.cmd(kTrigger, p)[0], kOk);
  h.run_until(5000);
  CHECK(h.hal.trigger_edges.empty());
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({P(100, 1, 1000)}))[0], kOk);
  CHECK_EQ(h.cmd(kEnd)[0], kOk);
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  h.run_until(5000 + 1000000 - 1);
  CHECK_EQ(h.ctl.trigger().pulses(), 125u);
  CHECK_EQ(h.hal.trigger_edges.front().first, uint64_t(5000));
  CHECK_EQ(h.hal.steps.front().t_us, uint64_t(6000));
  CHECK_EQ(h.hal.trigger_edges[1].first, uint64_t(6000));  // falling edge after 1 ms
  CHECK_EQ(h.hal.trigger_edges[2].first, uint64_t(13000));
}

// The first search, kept as the reference: every prescaler, ARR + 1 rounded half up, the strictly smaller error
// wins (so the smallest prescaler among equal errors).  65 536 64-bit divisions: fine here, seconds on the AVR.
static bool brute_force_trigger(uint32_t clk_hz, uint32_t fps_millihz, uint32_t& psc, uint32_t& arr) {
  const uint64_t target = uint64_t(clk_hz) * 1000u;
  uint64_t best_err = ~uint64_t(0);
  bool found = false;
  for (uint64_t p1 = 1; p1 <= 65536u; ++p1) {
    const uint64_t denom = uint64_t(fps_millihz) * p1;
    const uint64_t a1 = (target + denom / 2) / denom;
    if (a1 < 2) break;
    if (a1 > 65536u) continue;
    const uint64_t prod = denom * a1;
    const uint64_t err = prod > target ? prod - target : target - prod;
    if (err < best_err) {
      best_err = err;
      psc = uint32_t(p1 - 1);
      arr = uint32_t(a1 - 1);
      found = true;
      if (err == 0) break;
    }
  }
  return found;
}

static void test_trigger_search_matches_brute_force() {
  std::vector<uint32_t> rates = {1000, 23976, 24000, 25000, 29970, 30000, 50000, 59940, 60000, 100000, 119880,
                                 120000, 125000, 240000, 250000, 333333, 500000, 999999, 1000000};
  for (uint32_t f = 500; f <= 1000000; f += 997) rates.push_back(f);  // 0.5 Hz to 1 kHz, odd steps
  for (uint32_t clk : {16000000u, 2000000u, 84000000u}) {
    for (uint32_t f : rates) {
      TriggerTiming t;
      uint32_t psc = 0, arr = 0;
      const bool ref = brute_force_trigger(clk, f, psc, arr);
      const bool ok = compute_trigger(clk, f, 250000000u / f + 1u, t) == kOk;  // a pulse of a quarter period
      CHECK_EQ(ok, ref);
      if (ok && ref && (t.psc != psc || t.arr != arr)) {
        std::printf("clk %u Hz, %u mHz: psc/arr %u/%u, reference %u/%u\n", clk, f, t.psc, t.arr, psc, arr);
        CHECK(false);
      }
    }
  }
}

static void test_led_clock() {
  CHECK_EQ(led_mask(0, 10, 6), 0u);
  CHECK_EQ(led_mask(1234567, 10, 6), uint32_t(234 | (1 << 10)));
  CHECK_EQ(led_mask(65999000, 10, 6), uint32_t(999 | (1 << 10)));  // 65 s mod 64 = 1
  RigHarness h;
  h.run_until(3007500);
  CHECK_EQ(h.hal.led, uint32_t(7 | (3 << 10)));
  // Counted on millisecond by millisecond (and resynchronised after a pause) it still equals led_mask(now).
  for (uint64_t t = 3007500; t < 3007500 + 2500000; t += 997) {
    h.run_until(t);
    CHECK_EQ(h.hal.led, led_mask(t, 10, 6));
  }
  h.run_until(70000123);  // a 64 s jump: resynchronised by division, seconds wrap modulo 64
  CHECK_EQ(h.hal.led, led_mask(70000123, 10, 6));
  CHECK_EQ(led_mask_of(5, 3, 32, 6), 5u);
}

// LedClock counted on a millisecond at a time (as a board's timer interrupt does) equals led_mask() of the board time
// throughout, for every bit split, and next() is always the following millisecond's mask (what the interrupt writes
// first thing at that millisecond); a new split mid-count keeps the count.
static void test_led_clock_ticks() {
  const uint8_t splits[][2] = {{10, 6}, {7, 9}, {0, 8}, {10, 0}, {4, 28}, {10, 22}, {3, 0}, {0, 0}};
  for (const auto& sp : splits) {
    LedClock c;
    c.configure(sp[0], sp[1]);
    const uint64_t t0 = 62997000;  // 62.997 s: second and 64 s wraps within the run
    c.set(t0 + 400);
    int bad = 0;
    for (uint64_t k = 0; k < 2500; ++k) {
      const uint64_t t = t0 + 1000 * k;
      if (c.mask() != led_mask(t, sp[0], sp[1]) || c.next() != led_mask(t + 1000, sp[0], sp[1])) ++bad;
      c.tick();
    }
    CHECK_EQ(bad, 0);
  }
  LedClock c;  // from board time 0, as a timer board's clock starts
  CHECK_EQ(c.mask(), 0u);
  CHECK_EQ(c.next(), 1u);
  for (int k = 0; k < 1999; ++k) c.tick();
  CHECK_EQ(c.mask(), led_mask(1999000, 10, 6));
  c.configure(7, 9);
  CHECK_EQ(c.mask(), led_mask(1999000, 7, 9));
  CHECK_EQ(c.next(), led_mask(2000000, 7, 9));
  c.tick();
  CHECK_EQ(c.mask(), led_mask(2000000, 7, 9));
}

// A board whose timer keeps the LED clock (Hal::leds_on_timer): the controller never switches the LEDs nor wakes for
// them, changes and reads its clock only with that interrupt held, and what the interrupt writes (led_next, then
// led_tick) is board time's mask at each millisecond.
struct TimerLedHal : StubHal {
  int leds_calls = 0, holds = 0, held = 0, max_held = 0;
  void leds(uint32_t mask) override {
    StubHal::leds(mask);
    ++leds_calls;
  }
  bool leds_on_timer() const override { return true; }
  void hold_led_timer(bool hold) override {
    if (hold) ++holds;
    held += hold ? 1 : -1;
    if (held > max_held) max_held = held;
  }
};

static void test_led_clock_on_a_board_timer() {
  TimerLedHal hal;
  Controller ctl(hal);
  CHECK_EQ(ctl.next_due(), Controller::kNever);  // idle: nothing to wake for (the LEDs are the timer's)
  uint64_t shown = 0, now = 0;
  int bad = 0;
  for (uint64_t ms = 1; ms <= 3500; ++ms) {  // the interrupt at each millisecond; the controller's loop meanwhile
    hal.led = ctl.led_next();
    ctl.led_tick();
    shown = hal.led;
    if (shown != led_mask(ms * 1000, 10, 6)) ++bad;
    now = ms * 1000 + 500;
    ctl.service(now);
  }
  CHECK_EQ(bad, 0);
  CHECK_EQ(hal.leds_calls, 0);
  std::vector<uint8_t> p(5);
  p[0] = kCfgLedMsBits;
  put_u32(p.data() + 1, 7);
  uint8_t wire[kMaxEncoded];
  size_t n = encode_frame(kSetConfig, 1, p.data(), p.size(), wire, sizeof(wire));
  ctl.on_bytes(wire, n, now);
  n = encode_frame(kStatus, 2, nullptr, 0, wire, sizeof(wire));
  ctl.on_bytes(wire, n, now);
  CHECK(hal.holds >= 2 && hal.held == 0 && hal.max_held == 1);
  FrameReader r;
  uint32_t status_leds = 0;
  for (uint8_t b : hal.tx)
    if (r.feed(b) && r.error() == FrameError::None && r.frame().type == (kStatus | kResponseBit))
      status_leds = get_u32(r.frame().payload + 1 + 33);
  CHECK_EQ(status_leds, led_mask(3500000, 7, 6));  // the millisecond shown, in the new split
  CHECK_EQ(ctl.led_next(), led_mask(3501000, 7, 6));
  CHECK_EQ(hal.leds_calls, 0);
}

static void test_probe_calibration() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 30000))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMinSteps, -30000))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  auto r = h.cmd(kCalStart);
  CHECK_EQ(r[0], kOk);
  CHECK_EQ(r[1], 53);
  h.run_until(h.now + 400000000ull);
  std::vector<int32_t> pos_um;
  std::vector<int> count(53, 0);
  bool done = false;
  for (auto& f : h.frames()) {
    if (f.type == kEvtCalSamples) {
      if (count[f.payload[0]] == 0) pos_um.push_back(get_i32(f.payload + 1));
      count[f.payload[0]] += f.payload[7];
    }
    done |= f.type == kEvtCalDone;
  }
  CHECK(done);
  CHECK_EQ(pos_um.size(), size_t(53));
  for (int c : count) CHECK_EQ(c, 200);  // 4 s dwell at 50 Hz
  CHECK_EQ(pos_um[13], 52000);
  CHECK_EQ(pos_um[39], -52000);
  CHECK_EQ(pos_um[52], 0);
  CHECK_EQ(h.hal.steps.size(), size_t(52 * 2000));
  // 53 dwells of 4 s and 52 moves of 2 s.
  CHECK(h.hal.steps.back().t_us <= 53ull * 4000000 + 52ull * 2000000);
  // Travel limits too small for the routine: refused before moving.
  RigHarness g;
  arm(g);
  CHECK_EQ(g.cmd(kCalStart)[0], kTravelLimit);
}

// CAL_START with a channel samples that probe input (a multi-probe rig calibrates each on the rail); a channel
// the board lacks is refused before anything moves, and so is a longer payload.
static void test_probe_calibration_channel() {
  RigHarness h;
  h.hal.n_probe_channels = 2;
  h.hal.adc_time = true;  // channel ch reads (t / 100 + 1000 ch) mod 65536: a sample tells its channel
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 30000))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMinSteps, -30000))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  CHECK_EQ(h.cmd(kCalStart, {2})[0], kBadValue);  // channels 0..1 only
  CHECK_EQ(h.cmd(kCalStart, {1, 0})[0], kBadLength);
  CHECK(h.hal.steps.empty());
  const uint64_t t0 = h.now;
  auto r = h.cmd(kCalStart, {1});
  CHECK_EQ(r[0], kOk);
  CHECK_EQ(r[1], 53);
  h.run_until(h.now + 20000000ull);  // the first dwell: 200 samples at t0 + (2k + 1) * 10 ms
  int first = 0;
  for (auto& f : h.frames()) {
    if (f.type != kEvtCalSamples || f.payload[0] != 0) continue;
    const uint16_t k0 = get_u16(f.payload + 5);
    for (uint8_t i = 0; i < f.payload[7]; ++i, ++first) {
      const uint64_t t = t0 + (uint64_t(k0 + i) * 2u + 1u) * 10000u;
      CHECK_EQ(get_i32(f.payload + 8 + 4 * i), int32_t((t / 100u + 1000u) & 0xFFFFu));
    }
  }
  CHECK_EQ(first, 200);
}

static void test_probe_stream_schedule() {
  RigHarness h;
  h.hal.n_probe_channels = 2;
  h.hal.adc_time = true;
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  h.run_until(123456);
  auto req = [](uint16_t rate, uint8_t mask, uint8_t on) {
    return std::vector<uint8_t>{uint8_t(rate), uint8_t(rate >> 8), mask, on};
  };
  CHECK_EQ(h.cmd(kProbeStream, {100, 0, 1})[0], kBadLength);
  CHECK_EQ(h.cmd(kProbeStream, req(0, 1, 1))[0], kBadValue);
  CHECK_EQ(h.cmd(kProbeStream, req(2001, 1, 1))[0], kBadValue);
  CHECK_EQ(h.cmd(kProbeStream, req(100, 0, 1))[0], kBadValue);
  CHECK_EQ(h.cmd(kProbeStream, req(100, 0x4, 1))[0], kBadValue);  // channel 2 of a 2-channel board
  CHECK(!h.ctl.probe_stream().active());
  const uint64_t t_cmd = h.now;
  auto r = h.cmd(kProbeStream, req(100, 0x3, 1));
  CHECK_EQ(r[0], kOk);
  CHECK_EQ(r.size(), size_t(13));
  const uint64_t t0 = get_u64(r.data() + 1);
  const uint32_t period = get_u32(r.data() + 9);
  CHECK_EQ(period, 10000u);
  CHECK_EQ(t0, t_cmd + 10000u);
  h.run_until(t_cmd + 1000000u);  // samples at t0 + k * 10 ms up to t_cmd + 1 s: k = 0..99
  auto check_frames = [&](std::vector<RigHarness::SentFrame> fs, uint64_t& expect_us, size_t& n_sets,
                          size_t& n_frames) {
    for (const auto& f : fs) {
      if (f.type != kEvtProbeSamples) continue;
      ++n_frames;
      const uint64_t first = get_u64(f.payload);
      CHECK_EQ(first, expect_us);
      CHECK_EQ(get_u32(f.payload + 8), period);
      CHECK_EQ(f.payload[12], 0x3);
      const uint8_t n = f.payload[13];
      CHECK(n >= 1 && n <= rig::ProbeStream::kBatch);
      CHECK_EQ(size_t(f.len), size_t(14u + 2u * 2u * n));
      for (uint8_t i = 0; i < n; ++i) {
        const uint64_t t = first + uint64_t(i) * period;
        for (uint8_t c = 0; c < 2; ++c)
          CHECK_EQ(get_u16(f.payload + 14 + 4 * i + 2 * c), uint16_t((t / 100u + 1000u * c) & 0xFFFFu));
      }
      expect_us = first + uint64_t(n) * period;
      n_sets += n;
    }
  };
  uint64_t expect = t0;
  size_t sets = 0, nframes = 0;
  check_frames(h.frames(), expect, sets, nframes);
  CHECK_EQ(sets, size_t(96));  // six full frames of 16; four sets wait for the next frame
  CHECK_EQ(nframes, size_t(6));
  h.feed(h.wire(kProbeStream, req(0, 0, 0)));  // off: the last four go out first, then the answer
  const auto last = h.frames();
  CHECK_EQ(last.size(), size_t(2));
  CHECK_EQ(last.back().type, uint8_t(kProbeStream | rig::kResponseBit));
  CHECK_EQ(last.back().payload[0], kOk);
  check_frames(last, expect, sets, nframes);
  CHECK_EQ(sets, size_t(100));
  CHECK_EQ(expect, t0 + 100u * period);
  CHECK(!h.ctl.probe_stream().active());
  CHECK(h.ctl.next_due() == rig::Controller::kNever || h.ctl.next_due() > h.now);
  // Period rounding: 300 Hz -> 3333 µs.  A stream nobody heartbeats ends after the watchdog time, no fault.
  RigHarness g;
  CHECK_EQ(g.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 200))[0], kOk);
  r = g.cmd(kProbeStream, req(300, 1, 1));
  CHECK_EQ(r[0], kOk);
  CHECK_EQ(get_u32(r.data() + 9), 3333u);
  g.run_until(g.now + 1000000u);
  size_t g_sets = 0;
  for (const auto& f : g.frames()) {
    CHECK(f.type != kEvtFault);
    if (f.type == kEvtProbeSamples) g_sets += f.payload[13];
  }
  CHECK(!g.ctl.probe_stream().active());
  CHECK(g_sets >= 59 && g_sets <= 61);  // 200 ms at 3333 µs
  CHECK_EQ(g.ctl.fault(), kFaultNone);
}

static void test_queue_flow_control_and_wrap() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgWatchdogMs, 0))[0], kOk);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 1000000))[0], kOk);
  const size_t cap = Executor::kQueueCapacity;
  std::vector<Segment> chunk(kSegmentsPerAppend, P(1, 1, 50));
  size_t queued = 0;
  while (cap - queued >= chunk.size()) {
    CHECK_EQ(h.cmd(kAppend, RigHarness::segs(chunk))[0], kOk);
    queued += chunk.size();
  }
  while (queued < cap) {
    CHECK_EQ(h.cmd(kAppend, RigHarness::segs({P(1, 1, 50)}))[0], kOk);
    ++queued;
  }
  CHECK_EQ(h.ctl.executor().queued(), cap);
  auto r = h.cmd(kAppend, RigHarness::segs({P(1, 1, 50)}));
  CHECK_EQ(r[0], kQueueFull);
  CHECK_EQ(get_u16(r.data() + 1), 0);
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  // Stream 3000 more segments as space frees up: the ring buffer wraps.
  size_t sent = 0;
  while (sent < 3000) {
    h.run_until(h.now + 1000);
    auto a = h.cmd(kAppend, RigHarness::segs(chunk));
    if (a[0] == kOk) sent += chunk.size();
    else CHECK_EQ(a[0], kQueueFull);
  }
  CHECK_EQ(h.cmd(kEnd)[0], kOk);
  h.run_until(h.now + 50ull * (cap + sent) + 1000000);
  CHECK_EQ(h.hal.steps.size(), cap + sent);
  bool even = true;
  for (size_t i = 1; i < h.hal.steps.size(); ++i) even &= h.hal.steps[i].t_us - h.hal.steps[i - 1].t_us == 50;
  CHECK(even);  // no gap or jitter across refills
  CHECK_EQ(h.ctl.fault(), kFaultNone);
}

static void test_append_length_and_segment_rules() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 1000000))[0], kOk);
  auto many = RigHarness::segs(std::vector<Segment>(kSegmentsPerAppend, P(1, 1, 100)));
  CHECK_EQ(h.cmd(kAppend, many)[0], kOk);
  many[0] = kSegmentsPerAppend + 1;  // 19 segments would be 248 bytes: more than a frame holds
  CHECK_EQ(h.cmd(kAppend, many)[0], kBadLength);
  auto p = RigHarness::segs({P(1, 1, 100)});
  p.push_back(0);
  CHECK_EQ(h.cmd(kAppend, p)[0], kBadLength);  // a byte too many
  CHECK_EQ(h.cmd(kAppend, {0})[0], kBadLength);  // no segment
  Segment reserved = P(1, 1, 100);
  reserved.ctl |= Segment::kReservedBit;
  Segment plain_with_delta = Segment::make_ramp(2, true, 100u << 16, 5, 0, 0);
  plain_with_delta.ctl &= uint8_t(~Segment::kRampBit);
  const Segment ramp_dwell = Segment::make_ramp(0, true, 100u << 16, 0, 0, 0);
  const Segment bad_scale = Segment::make_ramp(2, true, 100u << 16, 0, 0, 25);
  // scale 16: delta in 2^-16 µs/step, jerk in 2^-12 µs/step².  Intervals 100, 90 µs, then the jerk
  // turns them up again: 90 + (-10 + 20) = 100 (not monotone)
  const Segment wiggle = Segment::make_ramp(3, true, 100u << 16, -(10 << 16), 20 << 12, 16);
  const Segment fine = Segment::make_ramp(3, true, 100u << 16, -(10 << 16), 5 << 12, 16);  // 100, 90, 85
  for (const Segment& bad : {reserved, plain_with_delta, ramp_dwell, bad_scale, wiggle}) {
    auto r = h.cmd(kAppend, RigHarness::segs({fine, bad}));
    CHECK_EQ(r[0], kBadValue);
    CHECK_EQ(r[3], 1);
  }
  CHECK_EQ(h.ctl.executor().queued(), size_t(kSegmentsPerAppend));  // all or nothing: only the good APPEND
  // Rate: both ends of a monotone ramp count.  At 11 kHz the shortest allowed interval is 91 µs:
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgMaxStepRateHz, 11000))[0], kOk);
  auto r = h.cmd(kAppend, RigHarness::segs({fine}));  // ends at 85 µs
  CHECK_EQ(r[0], kRateLimit);
  const Segment rising = Segment::make_ramp(3, true, 85u << 16, 5 << 16, 0, 16);  // starts at 85 µs
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({rising}))[0], kRateLimit);
  uint32_t shortest = 0;
  CHECK_EQ(check_segment(fine, 50000, &shortest), kOk);
  CHECK_EQ(shortest, 85u);
  CHECK_EQ(check_segment(rising, 50000, &shortest), kOk);
  CHECK_EQ(shortest, 85u);
  const Segment slower = Segment::make_ramp(3, true, 100u << 16, -(4 << 16), 0, 16);  // 100, 96, 92
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({slower}))[0], kOk);
}

// A ramp played on the executor: the step times follow t_k = S + floor((2^43 + v_1 + .. + v_k) / 2^44).
static void test_ramp_step_times() {
  RigHarness h;
  arm(h);
  CHECK_EQ(h.cmd(kSetConfig, RigHarness::cfg(kCfgTravelMaxSteps, 1000000))[0], kOk);
  // 400 steps from 100.5 µs, each 0.25 µs shorter, the decrease itself shrinking by 2^-12 µs a step
  // (down to 20.1 µs)
  const uint8_t e = 10;  // delta unit 2^-22 µs, jerk unit 2^-24 µs
  const int32_t delta = -(1 << 20), jerk = 1 << 12;
  const Segment s = Segment::make_ramp(400, false, (201u << 15), delta, jerk, e);
  CHECK_EQ(check_segment(s, 50000), kOk);
  CHECK_EQ(h.cmd(kAppend, RigHarness::segs({s, P(0, 1, 777), P(2, 1, 40)}))[0], kOk);
  CHECK_EQ(h.cmd(kEnd)[0], kOk);
  const uint64_t t0 = h.now;
  CHECK_EQ(h.cmd(kStart)[0], kOk);
  h.run_until(t0 + 200000);
  CHECK_EQ(h.hal.steps.size(), size_t(402));
  if (h.hal.steps.size() != 402) return;
  // exact in doubles here: all terms are multiples of 2^-24 µs below 2^40
  double acc = 0.5, v = 100.5, d = -0.25;
  bool exact = true;
  for (size_t k = 0; k < 400; ++k) {
    acc += v;
    exact &= h.hal.steps[k].t_us == t0 + uint64_t(acc) && !h.hal.steps[k].positive;
    v += d;
    d += 1.0 / 4096;
  }
  CHECK(exact);
  CHECK(h.hal.steps[399].t_us - h.hal.steps[398].t_us <= 21);  // the last interval: 20.1 µs
  const uint64_t last = h.hal.steps[399].t_us;
  CHECK_EQ(h.hal.steps[400].t_us, last + 777 + 40);  // dwell, then plain steps
  CHECK_EQ(h.hal.steps[401].t_us, last + 777 + 80);
  CHECK_EQ(h.ctl.executor().position(), -398);
}

// write_frame streams a frame through a callback with no frame buffer; it must give the bytes a plain
// COBS encoding of the whole body gives, for every payload length, split in two pieces anywhere, with
// random bytes, no zeros (the longest runs a frame has), mostly zeros and only zeros.  FrameReader decodes in place and gets the payload back.
static void test_streamed_frames_match_cobs_and_decode_in_place() {
  uint32_t rng = 12345;
  auto rnd = [&rng]() { rng = rng * 1103515245u + 12345u; return uint8_t(rng >> 16); };
  int n = 0;
  for (size_t len = 0; len <= kMaxPayload; ++len) {
    for (int pattern = 0; pattern < 4; ++pattern) {
      std::vector<uint8_t> payload(len);
      for (size_t i = 0; i < len; ++i) {
        const uint8_t r = rnd();
        payload[i] = pattern == 0 ? r : pattern == 1 ? uint8_t(r | 1) : pattern == 2 ? uint8_t(r % 3) : 0;
      }
      std::vector<uint8_t> body = {kProtocolVersion, 0x83, uint8_t(len)};
      body.insert(body.end(), payload.begin(), payload.end());
      const uint16_t crc = crc16_ccitt(body.data(), body.size());
      body.push_back(uint8_t(crc >> 8));
      body.push_back(uint8_t(crc));
      std::vector<uint8_t> want(body.size() + body.size() / 254 + 2);
      want.resize(cobs_encode(body.data(), body.size(), want.data()));
      want.push_back(0);
      const size_t split = len ? rnd() % (len + 1) : 0;
      std::vector<uint8_t> got;
      auto sink = [](void* ctx, const uint8_t* d, size_t k) {
        auto& v = *static_cast<std::vector<uint8_t>*>(ctx);
        v.insert(v.end(), d, d + k);
      };
      const size_t m = write_frame(sink, &got, 0x83, uint8_t(len), payload.data(), split,
                                   payload.data() + split, len - split);
      CHECK(m == got.size() && got == want);
      FrameReader r;
      bool done = false;
      for (uint8_t b : got) done = r.feed(b);
      CHECK(done && r.error() == FrameError::None && r.frame().len == len && r.frame().seq == uint8_t(len));
      CHECK(len == 0 || std::memcmp(r.frame().payload, payload.data(), len) == 0);
      ++n;
    }
  }
  std::vector<uint8_t> none;
  auto count = [](void* ctx, const uint8_t*, size_t k) { static_cast<std::vector<uint8_t>*>(ctx)->resize(k); };
  uint8_t big[kMaxPayload + 1] = {};
  CHECK_EQ(write_frame(count, &none, 1, 0, big, kMaxPayload, big, 1), size_t(0));  // too long: nothing
  CHECK(none.empty());
  std::printf("streamed frames: %d checked\n", n);
}

static void test_bit_length() {
  auto naive = [](uint64_t x) { unsigned n = 0; while (x) { ++n; x >>= 1; } return n; };
  uint64_t r = 0x9E3779B97F4A7C15ull;
  for (int i = 0; i < 20000; ++i) {
    r ^= r << 13; r ^= r >> 7; r ^= r << 17;
    const uint64_t x = r >> (i % 64);
    CHECK_EQ(bit_length(x), naive(x));
  }
  for (unsigned b = 0; b < 64; ++b) {
    CHECK_EQ(bit_length(uint64_t(1) << b), b + 1);
    CHECK_EQ(bit_length((uint64_t(1) << b) - 1), b);
  }
  CHECK_EQ(bit_length(~uint64_t(0)), 64u);
}

static void test_crc_matches_the_bitwise_definition() {
  auto bitwise = [](const std::vector<uint8_t>& d, uint16_t crc) {
    for (uint8_t byte : d) {
      crc = uint16_t(crc ^ (uint16_t(byte) << 8));
      for (int b = 0; b < 8; ++b) crc = (crc & 0x8000) ? uint16_t((crc << 1) ^ 0x1021) : uint16_t(crc << 1);
    }
    return crc;
  };
  uint32_t r = 7;
  for (int len = 0; len < 300; ++len) {
    std::vector<uint8_t> d(static_cast<size_t>(len));
    for (auto& b : d) { r = r * 1664525u + 1013904223u; b = uint8_t(r >> 24); }
    const uint16_t init = uint16_t(r);
    CHECK_EQ(crc16_ccitt(d.data(), d.size(), init), bitwise(d, init));
    CHECK_EQ(crc16_ccitt(d.data(), d.size()), bitwise(d, 0xFFFF));
  }
  const uint8_t check[] = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  CHECK_EQ(crc16_ccitt(check, 9), uint16_t(0x29B1));  // CRC-16/CCITT-FALSE check value
}


// The fast step path on the PC: a HAL with a StepRing whose "interrupt" (played here) takes each entry at its
// tick.  The same segments (plain, ramp, dwell) give the same step times and directions as the reference
// executor stepping when due; RUN_DONE waits for the last step; an abort mid-run drops what the ring holds
// and the position counts only the steps played.
struct RingHal : StubHal {
  rig::StepRing ring;
  uint64_t now = 0;
  int starts = 0;
  rig::StepRing* step_ring() override { return &ring; }
  void start_steps() override {
    ++starts;
    ring.running = true;
  }
  void stop_steps() override { ring.running = false; }
  // Plays every entry due by t (the consumer).  An entry's time is recovered from its 16-bit tick near `now`.
  void play_until(uint64_t t) {
    while (ring.running && ring.tail != ring.head) {
      const uint16_t e = ring.tick[ring.tail];
      const int16_t ahead = int16_t(uint16_t((e & 0xFFFEu) - uint16_t(now << 1)));
      const uint64_t at = uint64_t(int64_t(now) + ahead / 2);
      if (at > t) return;
      steps.push_back({at, (e & 1u) != 0});
      physical += (e & 1u) ? 1 : -1;
      now = at;
      ring.tail = uint8_t((ring.tail + 1) & rig::StepRing::kMask);
    }
    if (ring.tail == ring.head) ring.running = false;
  }
};

static void test_step_ring_matches_the_reference() {
  const std::vector<Segment> segs = {P(30, 1, 50), P(0, 1, 3000), Segment::make_ramp(400, false, (201u << 15), -(1 << 20), 1 << 12, 10),
                                     P(300, 1, 20), P(5, 0, 20000)};
  StubHal ref_hal;
  Executor ref(ref_hal);
  ref.travel_min = -100000;
  size_t bad = 0;
  CHECK_EQ(ref.append(segs.data(), segs.size(), &bad), kOk);
  ref.mark_end();
  CHECK_EQ(ref.start(1000), kOk);
  for (uint64_t t = 1000; ref.moving() && t < 2000000; ++t) ref.service(t);
  RingHal hal;
  Executor ex(hal);
  ex.travel_min = -100000;
  CHECK_EQ(ex.append(segs.data(), segs.size(), &bad), kOk);
  ex.mark_end();
  hal.now = 1000;
  CHECK_EQ(ex.start(1000), kOk);
  uint64_t done_at = 0;
  size_t most_ahead = 0;
  for (uint64_t t = 1000; t < 2000000 && !done_at; t += 7) {  // the main loop comes round every 7 µs
    hal.play_until(t);
    hal.now = t;
    ex.service(t);
    const size_t queued = uint8_t(hal.ring.head - hal.ring.tail) & rig::StepRing::kMask;
    most_ahead = queued > most_ahead ? queued : most_ahead;
    if (ex.take_event() == ExecEvent::RunDone) done_at = t;
  }
  CHECK_EQ(hal.steps.size(), ref_hal.steps.size());
  bool same = hal.steps.size() == ref_hal.steps.size();
  for (size_t i = 0; same && i < hal.steps.size(); ++i)
    same = hal.steps[i].t_us == ref_hal.steps[i].t_us && hal.steps[i].positive == ref_hal.steps[i].positive;
  CHECK(same);
  CHECK(most_ahead > 100);  // the ring ran ahead of the steps
  CHECK(done_at >= ref_hal.steps.back().t_us && done_at < ref_hal.steps.back().t_us + 8);
  CHECK_EQ(ex.position(), ref.position());
  CHECK_EQ(ex.executed(), ref.executed());

  // Abort mid-run: the ring's unplayed steps are dropped, position and executed count the played ones.
  RingHal hal2;
  Executor ex2(hal2);
  CHECK_EQ(ex2.append(segs.data(), 1, &bad), kOk);  // no END: the host is late with more
  hal2.now = 0;
  CHECK_EQ(ex2.start(0), kOk);
  for (uint64_t t = 0; t <= 800; t += 7) {
    hal2.play_until(t);
    hal2.now = t;
    ex2.service(t);
  }
  CHECK(uint8_t(hal2.ring.head - hal2.ring.tail) > 0);  // steps were waiting in the ring
  CHECK_EQ(ex2.position(), int32_t(hal2.steps.size()));
  ex2.abort();
  CHECK_EQ(ex2.position(), int32_t(hal2.steps.size()));
  CHECK_EQ(ex2.executed(), uint32_t(hal2.steps.size()));
  CHECK(hal2.ring.head == hal2.ring.tail && !hal2.ring.running);

  // The queue runs empty with no END: UNDERRUN when the ring's last step is due, not when it was written.
  RingHal hal3;
  Executor ex3(hal3);
  CHECK_EQ(ex3.append(segs.data(), 1, &bad), kOk);
  CHECK_EQ(ex3.start(0), kOk);
  uint64_t fault_at = 0;
  for (uint64_t t = 0; t <= 3000 && !fault_at; ++t) {
    hal3.play_until(t);
    hal3.now = t;
    ex3.service(t);
    if (ex3.take_event() == ExecEvent::Fault) fault_at = t;
  }
  CHECK_EQ(ex3.last_fault(), kFaultUnderrun);
  CHECK_EQ(fault_at, uint64_t(1500));  // the 30th step, 50 µs apart
  CHECK_EQ(hal3.steps.size(), size_t(30));
  // ... and a segment appended in time is played on without a gap
  RingHal hal4;
  Executor ex4(hal4);
  CHECK_EQ(ex4.append(segs.data(), 1, &bad), kOk);
  CHECK_EQ(ex4.start(0), kOk);
  for (uint64_t t = 0; t <= 5000; ++t) {
    if (t == 1400) {
      CHECK_EQ(ex4.append(segs.data(), 1, &bad), kOk);
      ex4.mark_end();
    }
    hal4.play_until(t);
    hal4.now = t;
    ex4.service(t);
    CHECK(ex4.take_event() != ExecEvent::Fault);
  }
  CHECK_EQ(hal4.steps.size(), size_t(60));
  if (hal4.steps.size() == 60) CHECK_EQ(hal4.steps[59].t_us, uint64_t(3000));
}

int main(int argc, char** argv) {
  const std::string dir = argc > 1 ? argv[1] : "firmware/vectors";
  test_vectors(dir);
  test_segment_vectors(dir);
  test_schedule_timing();
  test_limits_rejected_before_queueing();
  test_board_step_ceiling();
  test_bad_frames_never_execute();
  test_estop();
  test_watchdog();
  test_underrun_and_travel_fault();
  test_homing();
  test_trigger_eq_2_12();
  test_trigger_search_matches_brute_force();
  test_led_clock();
  test_led_clock_ticks();
  test_led_clock_on_a_board_timer();
  test_probe_calibration();
  test_probe_calibration_channel();
  test_queue_flow_control_and_wrap();
  test_append_length_and_segment_rules();
  test_ramp_step_times();
  test_probe_stream_schedule();
  test_step_ring_matches_the_reference();
  test_streamed_frames_match_cobs_and_decode_in_place();
  test_bit_length();
  test_crc_matches_the_bitwise_definition();
  std::printf("%d checks, %d failures\n", g_checks, g_failures);
  return g_failures ? 1 : 0;
}
