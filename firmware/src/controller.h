// The rig controller: protocol dispatch, arming, e-stop, heartbeat watchdog, camera trigger, LED
// binary clock, probe calibration and the step executor, all driven by service(now_us).
// A board calls on_byte() from its serial input and service() from a timer at next_due();
// the simulator does the same in simulated time.
#pragma once
#include <cstdint>

#include "executor.h"
#include "hal.h"
#include "led_clock.h"
#include "probe_cal.h"
#include "probe_stream.h"
#include "protocol.h"
#include "trigger.h"

namespace rig {

constexpr uint8_t kFirmwareMajor = 2, kFirmwareMinor = 0;

class Controller : public EventSink {
 public:
  static constexpr uint64_t kNever = ~uint64_t(0);

  explicit Controller(Hal& hal, uint32_t time_scale_milli = 1000)
      : hal_(hal), ex_(hal), time_scale_milli_(time_scale_milli) {}

  // A byte inside a frame is only stored (inline: a call per byte is most of its cost on an 8-bit core); the
  // frame is decoded and acted on at its delimiter (on_frame).
  void on_byte(uint8_t b, uint64_t now_us) {
    if (reader_.feed(b)) on_frame(now_us);
  }
  void on_bytes(const uint8_t* d, size_t n, uint64_t now_us) {
    for (size_t i = 0; i < n; ++i) on_byte(d[i], now_us);
  }
  void service(uint64_t now_us);
  uint64_t next_due() const;

  void send_event(uint8_t type, const uint8_t* payload, size_t n, const uint8_t* more = nullptr,
                  size_t n_more = 0) override;

  const Executor& executor() const { return ex_; }
  // Boards with timed step output: fn(ctx) runs between the segments of an APPEND being checked and
  // should call produce_steps() with the board time (Executor::set_check_hook).
  void set_check_hook(void (*fn)(void*), void* ctx) { ex_.set_check_hook(fn, ctx); }
  // The step ring fed, the camera trigger's next edge worked out (the board hands it to its timer after) and the
  // LED clock brought up to date (where the controller switches it).
  void produce_steps(uint64_t now_us) {
    ex_.service(now_us);
    trig_.service(now_us, hal_);
    service_leds(now_us);
  }
  // The fastest step rate this board keeps up with (Hz): read-only BOARD_MAX_STEP_RATE_HZ, the cap on
  // MAX_STEP_RATE_HZ (lowered to it now).  Called once by the board port before any command.
  void set_board_step_ceiling(uint32_t hz);
  const Trigger& trigger() const { return trig_; }
  const ProbeStream& probe_stream() const { return stream_; }
  bool armed() const { return armed_; }
  uint8_t fault() const { return fault_; }
  uint32_t bad_frames() const { return bad_frames_; }
  uint32_t good_frames() const { return good_frames_; }
  bool watchdog_active() const { return ex_.moving() || cal_.active(); }
  // A board that keeps the LED clock on its timer (Hal::leds_on_timer): its interrupt at the start of each
  // millisecond of board time writes led_next() to the LEDs, then calls led_tick() (the LED clock only).
  uint32_t led_next() const { return leds_.next(); }
  void led_tick() { leds_.tick(); }
  uint32_t led_mask_now();  // what the LEDs show (STATUS)

 private:
  void on_frame(uint64_t now_us);
  void service_leds(uint64_t now_us);
  void dispatch(const Frame& f, uint64_t now_us);
  void respond(const Frame& f, uint8_t result, const uint8_t* data = nullptr, size_t n = 0);
  void raise_fault(uint8_t code, uint64_t now_us);
  void stop_all();
  uint8_t set_config(uint8_t key, int32_t v);
  bool get_config(uint8_t key, int32_t& v) const;

  Hal& hal_;
  Executor ex_;
  Trigger trig_;
  ProbeCal cal_;
  ProbeStream stream_;
  FrameReader reader_;
  uint32_t time_scale_milli_;
  bool armed_ = false;
  uint8_t fault_ = kFaultNone;
  uint32_t watchdog_ms_ = 250;
  uint64_t watchdog_us_ = 250000;  // watchdog_ms_ in µs (no 64-bit multiply on every visit of an 8-bit core)
  uint64_t last_rx_us_ = 0;
  uint32_t bad_frames_ = 0, good_frames_ = 0;
  uint8_t evt_seq_ = 0;
  LedClock leds_;                    // counts from board time 0 (a timer board's interrupt ticks it from then on)
  uint64_t next_led_us_ = 0;         // without a timer: when the controller switches the LEDs next
  bool led_synced_ = false;          // without a timer: leds_ set from board time (later: counted on)
  uint32_t timer_clk_hz_ = 16000000;
};

}  // namespace rig
