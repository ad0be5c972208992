// Probe auto-calibration (thesis §2.3.2 "Extra Built-in Function", §4.2): the probe rail moves
// n_up x step up, n_down x step down, n_up2 x step up (defaults 13, 26, 13 x 4 mm; 2 s move, 4 s
// dwell), sampling the probe ADC during a dwell before the first move and after every move, so
// n_up + n_down + n_up2 + 1 (= 53) points are streamed as EVT_CAL_SAMPLES batches.
#pragma once
#include <cstdint>

#include "executor.h"
#include "hal.h"

namespace rig {

class EventSink {
 public:
  virtual ~EventSink() = default;
  // One event frame whose payload is payload[0..n) followed by more[0..n_more).
  virtual void send_event(uint8_t type, const uint8_t* payload, size_t n, const uint8_t* more = nullptr,
                          size_t n_more = 0) = 0;
};

class ProbeCal {
 public:
  static constexpr uint64_t kNever = ~uint64_t(0);
  static constexpr uint8_t kBatch = 50;

  int32_t step_um = 4000, n_up = 13, n_down = 26, n_up2 = 13;
  int32_t move_ms = 2000, dwell_ms = 4000, sample_hz = 50, steps_per_mm = 500;
  uint8_t channel = 0;  // the probe input sampled (CAL_START's channel; 0: probe_adc, the routine's own input)

  Result start(uint64_t now_us, Executor& ex);
  void on_move_done(uint64_t t_us, Executor& ex);
  void service(uint64_t now_us, Executor& ex, Hal& hal, EventSink& sink);
  uint64_t next_due() const;
  bool active() const { return phase_ != Phase::Idle; }
  void abort() { phase_ = Phase::Idle; }
  int32_t points() const { return n_up + n_down + n_up2 + 1; }

 private:
  enum class Phase : uint8_t { Idle, Dwell, Move };
  void begin_dwell(uint64_t t_us);
  void flush(EventSink& sink);
  int32_t move_dir(int32_t m) const { return (m < n_up || m >= n_up + n_down) ? 1 : -1; }

  Phase phase_ = Phase::Idle;
  int32_t point_ = 0, move_ = 0, steps_ = 0, start_pos_ = 0, pos_um_ = 0;
  uint32_t interval_us_ = 0;
  uint64_t dwell_t0_ = 0;
  uint32_t n_samples_ = 0, sample_ = 0, batch_first_ = 0;
  uint8_t batch_n_ = 0;
  uint8_t batch_[4 * kBatch] = {};  // samples as they go on the wire (i32 LE): sent with no copy
  Executor* ex_ = nullptr;
};

}  // namespace rig
