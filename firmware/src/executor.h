// Step-schedule executor: plays segments (step count, interval, direction) from a ring buffer at
// exact times (first step of a segment one interval after the previous segment ended), enforces
// the maximum step rate and the soft travel limits, homes against the limit switch and jogs.
#pragma once
#include <cstdint>

#include "hal.h"
#include "messages.h"
#include "ring_buffer.h"

// Segment queue capacity: a compile-time board parameter (RAM-limited boards build with a smaller
// -DRIG_QUEUE_CAPACITY=N); HELLO reports it as queue_capacity, so the host sizes its flow control.
#ifndef RIG_QUEUE_CAPACITY
#define RIG_QUEUE_CAPACITY 512
#endif

namespace rig {

struct Segment {
  uint16_t steps = 0;        // 0 = dwell: wait interval_us once, no step
  uint8_t dir = 1;           // 1 = positive (position increases), 0 = negative
  uint32_t interval_us = 0;  // time before each step of the segment
};

enum class Mode : uint8_t { Idle = 0, Run = 1, Jog = 2, Home = 3 };
enum class ExecEvent : uint8_t { None = 0, RunDone, JogDone, HomeDone, Fault };

class Executor {
 public:
  static constexpr size_t kQueueCapacity = RIG_QUEUE_CAPACITY;
  static constexpr uint64_t kNever = ~uint64_t(0);

  explicit Executor(Hal& hal) : hal_(hal) {}

  // Configuration (host-settable through SET_CONFIG).
  uint32_t max_step_rate_hz = 50000;
  uint32_t board_max_step_rate_hz = 0;  // what this board can step (0: no ceiling); max_step_rate_hz stays below
  int32_t travel_min = -12500, travel_max = 12500;  // micro-steps
  uint32_t homing_interval_us = 500, homing_max_steps = 200000, homing_backoff_steps = 500;

  // Validates all n segments (rate, travel, space) and queues them all, or none.
  Result append(const Segment* segs, size_t n, size_t* bad_index);
  void mark_end() { end_marked_ = true; }
  Result clear();
  Result start(uint64_t now_us);
  Result jog(int32_t steps, uint32_t interval_us, uint64_t now_us);
  Result home(uint64_t now_us);
  void abort();  // stop at once, drop the queue
  void fault(uint8_t code);
  void service(uint64_t now_us);  // performs every action due at or before now_us
  uint64_t next_due() const { return mode_ == Mode::Idle ? kNever : next_due_; }
  ExecEvent take_event() { ExecEvent e = event_; event_ = ExecEvent::None; return e; }

  Mode mode() const { return mode_; }
  bool moving() const { return mode_ != Mode::Idle; }
  int32_t position() const { return position_; }
  bool homed() const { return homed_; }
  uint32_t executed() const { return executed_; }
  uint8_t last_fault() const { return fault_; }
  size_t queued() const { return queue_.size(); }
  size_t queue_free() const { return queue_.free(); }
  uint64_t last_step_us() const { return last_step_us_; }

 private:
  bool rate_ok(uint32_t interval_us) const;
  bool in_travel(int64_t pos) const { return pos >= travel_min && pos <= travel_max; }
  void load_next(uint64_t base_us);
  void do_step(uint64_t t);

  Hal& hal_;
  RingBuffer<Segment, kQueueCapacity> queue_;
  Mode mode_ = Mode::Idle;
  Segment cur_;
  uint32_t remaining_ = 0;
  uint64_t next_due_ = 0, last_step_us_ = 0;
  int32_t position_ = 0;
  int64_t queued_end_ = 0;
  uint32_t executed_ = 0, homing_count_ = 0;
  bool end_marked_ = false, homed_ = false, backing_off_ = false;
  uint8_t fault_ = kFaultNone;
  ExecEvent event_ = ExecEvent::None;
};

}  // namespace rig
