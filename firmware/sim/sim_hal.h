// Simulated board: a stepper axis with a limit switch, an e-stop input, a wave probe on the rail
// (reading = offset + gain * water level relative to the probe + Gaussian noise, ADC counts, with
// water level = -rail position + an optional regular wave at the probe, wave_mm * sin(2 pi wave_hz t) with t
// the board time: rig_sim --probe-wave MM:HZ; default none, a still tank), LEDs, the trigger line and the serial port
// (a pty master, or the connected end of rig_sim --socket).
// The probe ADC has --probe-channels N inputs (default 3, the virtual flume's probes); all read the same model, each
// with its own noise and, with --probe-channel-gains G0,G1,…, its own gain (counts per mm; default --probe-gain).
// SIMULATION ONLY, the water: rig_sim --probe-water PATH (default SOCKET_PATH.water with --socket) is a table the
// host writes (drivers/probe_stream.py write_sim_water) of the water level at each probe, mm, on CLOCK_MONOTONIC;
// while the board time maps into its span (board µs / speed after the simulator's start), channel c reads column c
// (linear interpolation) instead of -rail + wave: the run's simulated surface at that probe's position, the axis
// being the wavemaker's plunger then, not the rail.  It plays the role of the water; no board reads it.
// The trigger line can be wired to simulated cameras (rig_sim --trigger-out HOST:PORT, the "trigger cable"):
// each rising edge is one UDP datagram "TRG1" + u32 edge count + u64 board time in µs (little-endian).
#pragma once
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <mutex>
#include <string_view>
#include <vector>

#include "../src/hal.h"
#include "../src/protocol.h"

// The water table of --probe-water (see above): level_mm[i * columns + c], probe channel c's water level at
// CLOCK_MONOTONIC t0_s + i * dt_s (a channel without a column reads the probe model).
struct SimWater {
  double t0_s = 0.0, dt_s = 1e-3;
  size_t columns = 1;
  std::vector<float> level_mm;
  // Channel ch's level at CLOCK_MONOTONIC time t (s); false outside the table's span or columns.
  bool at(double t, size_t ch, double* mm) const {
    const size_t rows = level_mm.size() / columns;
    const double x = (t - t0_s) / dt_s;
    if (rows == 0 || ch >= columns || !(x >= 0.0) || x > double(rows - 1)) return false;
    const size_t i = size_t(x);
    const double f = x - double(i);
    const float a = level_mm[i * columns + ch];
    *mm = i + 1 < rows ? a * (1.0 - f) + level_mm[(i + 1) * columns + ch] * f : a;
    return true;
  }
};

// Reads a water file: text lines "tankside-sim-water 1", "clock CLOCK_MONOTONIC", "token K", "t0_s T", "dt_s D",
// "n N", "columns C", "f32le", one newline, then N rows of C levels (mm) as little-endian float32.  Null when it is
// not one; *token is the file's token (the host waits for it in PATH.ok, written once the table is in use).
inline std::shared_ptr<SimWater> read_sim_water(const char* path, unsigned long long* token) {
  FILE* f = std::fopen(path, "rb");
  if (!f) return nullptr;
  auto w = std::make_shared<SimWater>();
  int version = 0;
  char clock_name[32] = {};
  long n = 0, cols = 0;
  bool ok = std::fscanf(f, " tankside-sim-water %d clock %31s token %llu t0_s %lf dt_s %lf n %ld columns %ld f32le",
                        &version, clock_name, token, &w->t0_s, &w->dt_s, &n, &cols) == 7 &&
            version == 1 && std::string_view(clock_name) == "CLOCK_MONOTONIC" && w->dt_s > 0 && n > 0 &&
            cols > 0 && cols <= 16 && n <= 50000000L / cols && std::fgetc(f) == '\n';
  if (ok) {
    w->columns = size_t(cols);
    w->level_mm.resize(size_t(n) * size_t(cols));
    ok = std::fread(w->level_mm.data(), sizeof(float), w->level_mm.size(), f) == w->level_mm.size();
  }
  std::fclose(f);
  return ok ? w : nullptr;
}

struct SimHal : rig::Hal {
  std::atomic<int> fd{-1};  // the serial port; -1 while no host is connected (--socket): bytes are dropped
  FILE* step_log = nullptr;
  bool dir = true, estop = false;
  int64_t physical = 0;         // micro-steps from the power-on position
  int64_t switch_at = -2500;    // limit switch active at or below this physical position
  double steps_per_mm = 500.0;  // rail: 4 mm lead, 2000 micro-steps per revolution
  double gain = 200.0, offset = 32768.0, noise = 3.0;  // counts per mm, counts, counts (1 sigma)
  double wave_mm = 0.0, wave_hz = 0.0;                 // regular wave at the probe: amplitude, frequency
  double mono0_s = 0.0, speed = 1.0;                   // CLOCK_MONOTONIC s at board time 0; board s per wall s
  std::shared_ptr<const SimWater> water;               // --probe-water's table (null: none), swapped by its reader
  std::mutex water_lock;
  uint64_t rng = 0x9E3779B97F4A7C15ull;
  uint32_t led = 0;
  uint64_t trigger_rises = 0;
  uint64_t dropped = 0;

  double uniform() {  // splitmix64 -> (0, 1)
    uint64_t z = (rng += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    return (double(z >> 11) + 0.5) / 9007199254740992.0;
  }
  double gauss() { return std::sqrt(-2.0 * std::log(uniform())) * std::cos(6.283185307179586 * uniform()); }

  void set_direction(bool positive) override { dir = positive; }
  void step_pulse(uint64_t now_us) override {
    physical += dir ? 1 : -1;
    if (step_log) std::fprintf(step_log, "%llu %d %lld\n", (unsigned long long)now_us, dir ? 1 : -1,
                               (long long)physical);
  }
  bool limit_switch() override { return physical <= switch_at; }
  bool estop_input() override { return estop; }
  void set_water(std::shared_ptr<const SimWater> w) {
    std::lock_guard<std::mutex> g(water_lock);
    water = std::move(w);
  }
  // The water level probe channel ch sees at board time now_us (mm): the host's water table where it has one for
  // this time and channel, else still water relative to the rail, plus the wave (every channel alike).
  double level_mm(uint8_t ch, uint64_t now_us) {
    std::shared_ptr<const SimWater> w;
    {
      std::lock_guard<std::mutex> g(water_lock);
      w = water;
    }
    double mm = 0.0;
    if (w && w->at(mono0_s + double(now_us) * 1e-6 / speed, ch, &mm)) return mm;
    return -double(physical) / steps_per_mm + wave_mm * std::sin(6.283185307179586 * wave_hz * double(now_us) * 1e-6);
  }
  // The probes: n_probes ADC channels (rig_sim --probe-channels, the virtual flume's three probes by default), each
  // with its own noise; channel 0 is the one the calibration routine reads (probe_adc).
  uint8_t n_probes = 3;
  double channel_gain[4] = {0.0, 0.0, 0.0, 0.0};  // counts per mm of each input (--probe-channel-gains; 0: gain)
  uint8_t probe_channels() override { return n_probes; }
  int32_t probe_adc_channel(uint8_t ch, uint64_t now_us) override {
    if (ch >= n_probes) return 0;
    const double g = channel_gain[ch] > 0.0 ? channel_gain[ch] : gain;
    const double v = offset + g * level_mm(ch, now_us) + noise * gauss();
    return int32_t(std::lround(v < 0 ? 0 : (v > 65535 ? 65535 : v)));
  }
  int32_t probe_adc(uint64_t now_us) override { return probe_adc_channel(0, now_us); }
  void leds(uint32_t mask) override { led = mask; }
  int trigger_fd = -1;  // UDP socket of the trigger cable (-1: no cable)
  sockaddr_in trigger_to[4] = {};
  int n_trigger_to = 0;
  void trigger_output(bool level, uint64_t now_us) override {
    if (!level) return;
    ++trigger_rises;
    if (trigger_fd < 0) return;
    uint8_t msg[16] = {'T', 'R', 'G', '1'};
    const uint32_t n = uint32_t(trigger_rises);
    for (int i = 0; i < 4; ++i) msg[4 + i] = uint8_t(n >> (8 * i));
    for (int i = 0; i < 8; ++i) msg[8 + i] = uint8_t(now_us >> (8 * i));
    for (int i = 0; i < n_trigger_to; ++i)
      (void)sendto(trigger_fd, msg, sizeof(msg), MSG_DONTWAIT, reinterpret_cast<const sockaddr*>(&trigger_to[i]),
                   sizeof(trigger_to[i]));
  }
  // The controller streams a frame out in pieces (rig::write_frame); they are gathered here and go to
  // the pty as one write() per frame, at its 0x00 delimiter (one wake-up of the host's reader per frame).
  uint8_t frame_buf[rig::kMaxEncoded + 8] = {};
  size_t frame_n = 0;
  void write(const uint8_t* d, size_t n) override {
    for (size_t i = 0; i < n; ++i) {
      if (frame_n < sizeof(frame_buf)) frame_buf[frame_n++] = d[i];
      if (d[i] == 0 || frame_n == sizeof(frame_buf)) {
        write_now(frame_buf, frame_n);
        frame_n = 0;
      }
    }
  }
  void write_now(const uint8_t* d, size_t n) {
    size_t off = 0;
    int waited_ms = 0;
    while (off < n) {
      const int f = fd.load();
      if (f < 0) break;
      ssize_t w = ::write(f, d + off, n - off);
      if (w > 0) { off += size_t(w); continue; }
      if (w < 0 && errno != EAGAIN && errno != EINTR) break;
      if (waited_ms >= 200) break;  // nobody reading: drop, as a UART would
      pollfd p{f, POLLOUT, 0};
      poll(&p, 1, 10);
      waited_ms += 10;
    }
    dropped += n - off;
  }
};
