// Camera trigger pulse train, timed as in thesis eq. 2.12:
//   f_trigger = T_clk / ((ARR + 1)(PSC + 1))
// compute_trigger() picks the prescaler PSC and auto-reload ARR (both 16-bit) that give the frame
// rate closest to the request (smallest PSC on ties, i.e. the finest resolution), and the pulse width
// in timer ticks.  Trigger then emits edges at exact multiples of the period from its start tick.
#pragma once
#include <cstdint>

#include "hal.h"
#include "messages.h"

namespace rig {

struct TriggerTiming {
  uint32_t psc = 0, arr = 0;      // register values (0..65535)
  uint32_t width_ticks = 0;       // pulse width in prescaled timer ticks
  uint64_t actual_millihz = 0;    // resulting frequency, mHz (rounded)
};

Result compute_trigger(uint32_t clk_hz, uint32_t fps_millihz, uint32_t width_us, TriggerTiming& out);

class Trigger {
 public:
  static constexpr uint64_t kNever = ~uint64_t(0);
  enum Enable : uint8_t { kOff = 0, kWithStart = 1, kNow = 2 };

  Result configure(uint32_t clk_hz, uint32_t fps_millihz, uint32_t width_us, uint8_t enable,
                   uint32_t max_pulses);
  const TriggerTiming& timing() const { return timing_; }
  uint8_t enable() const { return enable_; }
  void start(uint64_t now_us);
  void stop(Hal& hal);
  bool running() const { return running_; }
  void service(uint64_t now_us, Hal& hal);
  uint64_t next_due() const { return running_ ? next_edge_ : kNever; }
  uint64_t next_fall() const { return running_ ? edge_time(true) : kNever; }  // this pulse's or the next's
  uint32_t pulses() const { return pulses_; }
  uint64_t start_us() const { return t0_; }

 private:
  // Pulse pulses_'s rise or fall: t0 + floor((n·P + W) · 10^6 / clk) µs (P the period, W the width in timer
  // clocks), kept by adding one period at a time (a 64-bit multiply and divide per edge took ~200 µs on the
  // Mega, 4 % of its time at 100 fps).
  uint64_t edge_time(bool falling) const {
    return t0_ + rise_us_ + (falling ? width_q_ + (rem_ + width_r_ >= clk_hz_ ? 1u : 0u) : 0u);
  }
  void next_pulse();
  TriggerTiming timing_;
  uint64_t rise_us_ = 0;                          // pulse n's rise from t0
  uint32_t period_q_ = 0, width_q_ = 0;           // P·10^6 / clk, W·10^6 / clk, floor (configure: < 2^32)
  uint32_t period_r_ = 0, width_r_ = 0, rem_ = 0;  // their remainders (< clk), n·P·10^6 mod clk
  uint32_t clk_hz_ = 16000000, max_pulses_ = 0;
  uint8_t enable_ = kOff;
  bool running_ = false, high_ = false;
  uint64_t t0_ = 0, next_edge_ = 0;
  uint32_t pulses_ = 0;
};

}  // namespace rig
