// Step-schedule executor: plays segments from a ring buffer at exact times (first step of a segment
// one interval after the previous segment ended), enforces the maximum step rate and the soft travel
// limits, homes against the limit switch and jogs.  A segment is plain (steps a whole number of µs
// apart, or a dwell) or a ramp: intervals that change by a constant second difference, in 2^-44 µs
// fixed point (firmware/PROTOCOL.md, "Segments and timing"; pipeline/wavemaker/step_segments.py mirrors it).
#pragma once
#include <cstdint>

#include "hal.h"
#include "messages.h"
#include "ring_buffer.h"

// Segment queue capacity: a compile-time board parameter (RAM-limited boards build with a smaller
// -DRIG_QUEUE_CAPACITY=N); HELLO reports it as queue_capacity, so the host sizes its flow control.
#ifndef RIG_QUEUE_CAPACITY
#define RIG_QUEUE_CAPACITY 4096
#endif

namespace rig {

// The ramp loop's state for the Mega's assembly version (ramp_fill.S of the Mega port): layout fixed (offsets there).
struct RampBatch {
  uint32_t v[2], d[2], j[2], f[2];  // 0, 8, 16, 24: the fixed-point sums, little-endian 64-bit
  uint32_t t, horizon;              // 32, 36: next step's time, last time that may be written (µs mod 2^32)
  uint16_t* ring;                   // 40: StepRing::tick
  volatile uint8_t* head;           // 42: StepRing::head
  uint8_t h, dir, n_left, stop_last, written;  // 44..48
};
extern "C" void rig_ramp_fill(RampBatch* b);

// One APPEND segment, stored as it came (13 bytes on the wire and, unpadded, on an 8-bit board).
struct Segment {
  static constexpr uint8_t kDirBit = 0x80, kRampBit = 0x40, kReservedBit = 0x20, kScaleMask = 0x1F;
  static constexpr uint8_t kMaxScale = 24;
  static constexpr unsigned kFracBits = 44;  // ramp arithmetic: 2^-44 µs

  uint16_t steps = 0;    // plain: 0 = dwell (wait interval once, no step)
  uint8_t ctl = 0;       // bit 7 direction (1 = +), bit 6 ramp, bit 5 reserved (0), bits 0..4 scale
  uint32_t interval = 0; // plain: whole µs before each step; ramp: the first interval, 2^-16 µs
  uint8_t delta[3] = {}; // ramp: i24, first difference of the intervals, 2^(scale-32) µs/step
  uint8_t jerk[3] = {};  // ramp: i24, second difference, 2^(2 scale-44) µs/step²

  bool positive() const { return (ctl & kDirBit) != 0; }
  bool ramp() const { return (ctl & kRampBit) != 0; }
  uint8_t scale() const { return ctl & kScaleMask; }
  int32_t delta24() const { return i24(delta); }
  int32_t jerk24() const { return i24(jerk); }
  static int32_t i24(const uint8_t* b) {
    const uint32_t u = uint32_t(b[0]) | (uint32_t(b[1]) << 8) | (uint32_t(b[2]) << 16);
    return (u & 0x800000u) ? int32_t(u | 0xFF000000u) : int32_t(u);
  }
  static constexpr size_t kWireBytes = 13;
  void read(const uint8_t* p);   // from the 13 wire bytes (little-endian)
  void write(uint8_t* p) const;  // to them
  // A plain segment: steps (0 = dwell) exactly interval_us apart, as protocol v1 had.
  static Segment plain(uint16_t steps, bool positive, uint32_t interval_us);
  static Segment make_ramp(uint16_t steps, bool positive, uint32_t interval_q16, int32_t delta,
                           int32_t jerk, uint8_t scale);
};

// Number of bits in x (0 for 0): the overflow guards of check_segment.
unsigned bit_length(uint64_t x);

// Checks one segment as APPEND does: kOk, kBadValue (malformed, or a ramp whose intervals are not
// monotone or out of range) or kRateLimit (its shortest interval, in whole µs, times max_step_rate_hz
// is below 10^6).  min_interval_us gets that shortest interval.
Result check_segment(const Segment& s, uint32_t max_step_rate_hz, uint32_t* min_interval_us = nullptr);

enum class Mode : uint8_t { Idle = 0, Run = 1, Jog = 2, Home = 3 };
enum class ExecEvent : uint8_t { None = 0, RunDone, JogDone, HomeDone, Fault };

class Executor {
 public:
  static constexpr size_t kQueueCapacity = RIG_QUEUE_CAPACITY;
  static constexpr uint64_t kNever = ~uint64_t(0);

  explicit Executor(Hal& hal) : hal_(hal), ring_(hal.step_ring()) {}

  // Configuration (host-settable through SET_CONFIG).
  uint32_t max_step_rate_hz = 50000;
  uint32_t board_max_step_rate_hz = 0;  // what this board can step (0: no ceiling); max_step_rate_hz stays below
  int32_t travel_min = -12500, travel_max = 12500;  // micro-steps
  uint32_t homing_interval_us = 500, homing_max_steps = 200000, homing_backoff_steps = 500;

  // Validates all n segments (rate, travel, space) and queues them all, or none.
  Result append(const Segment* segs, size_t n, size_t* bad_index);
  // The same for n segments in their 13-byte wire form (APPEND's payload, read in place).
  Result append_wire(const uint8_t* wire, size_t n, size_t* bad_index);
  void mark_end() { end_marked_ = true; }
  Result clear();
  Result start(uint64_t now_us);
  Result jog(int32_t steps, uint32_t interval_us, uint64_t now_us);
  Result home(uint64_t now_us);
  void abort();  // stop at once, drop the queue
  void fault(uint8_t code);
  // Performs every action due at or before now_us; on a board with timed step output (Hal::step_ring) the
  // steps of a run or jog due up to now_us + StepRing::kLeadUs go into the board's step ring, as far as it
  // has room, and the run ends (RUN_DONE, JOG_DONE) when its last step is due.
  void service(uint64_t now_us);
  // When service() has work next (the ring's lead already taken off); in the past while a full ring waits.
  uint64_t next_due() const;
  ExecEvent take_event() { ExecEvent e = event_; event_ = ExecEvent::None; return e; }
  // Called between the segments of an APPEND while they are checked (a board keeps its step queue fed there:
  // checking 18 ramp segments takes ~5 ms on the Mega).  An abort meanwhile fails the APPEND (NOT_ARMED).
  void set_check_hook(void (*fn)(void*), void* ctx) {
    check_hook_ = fn;
    check_ctx_ = ctx;
  }
  // The board's hook, when it set one (it calls service() on its own clock): the controller's further rounds.
  bool call_check_hook() {
    if (check_hook_) check_hook_(check_ctx_);
    return check_hook_ != nullptr;
  }

  Mode mode() const { return mode_; }
  bool moving() const { return mode_ != Mode::Idle; }
  // Position and steps executed as the motor has them: steps in a board's step ring count once played.
  int32_t position() const {
    uint32_t n = 0;
    return ring_ ? position_ - ring_->pending(&n) : position_;
  }
  bool homed() const { return homed_; }
  uint32_t executed() const {
    uint32_t n = 0;
    if (ring_) ring_->pending(&n);
    return executed_ - n;
  }
  // START's time base is this far after the command on a board with a step ring, so the main loop has the
  // first steps in the ring before they are due (START answers with the base; 0 elsewhere).  3 ms: filling an
  // empty 256-entry ring takes 1.9 ms on the Mega, and the camera trigger's first edge (due at the base) must
  // be handed to the timer before it is due (with 1 ms it was set late by software, its fall 2.8 ms late).
  static constexpr uint32_t kRingStartLeadUs = 3000;
  uint32_t start_lead_us() const { return ring_ ? kRingStartLeadUs : 0u; }
  // A board's step ring is full: nothing to do until its interrupt takes a step out.
  bool ring_full() const { return ring_ && ring_->running && ring_->room() < StepRing::kBatch; }
  uint8_t last_fault() const { return fault_; }
  size_t queued() const { return queue_.size(); }
  size_t queue_free() const { return queue_.free(); }
  uint64_t last_step_us() const { return last_step_us_; }

 private:
  bool rate_ok(uint32_t interval_us) const;
  template <typename Get>
  Result append_with(Get get, size_t n, size_t* bad_index);
  bool in_travel(int64_t pos) const { return pos >= travel_min && pos <= travel_max; }
  void load_next(uint64_t base_us);
  void do_step(uint64_t t);
  void finish(ExecEvent e, uint64_t at_us);  // the run or jog is over at at_us (its last step's time)
  void fill_ring(uint64_t now_us);  // the current segment's steps into ring_, 32-bit arithmetic only
  template <bool kRamp>
  void fill_ring_as(uint64_t now_us);
  uint32_t fill_ramp(StepRing& r, uint8_t& h, uint32_t& t, uint32_t& last, uint32_t cap, uint32_t rem,
                     uint32_t horizon, uint32_t now32, uint16_t dir);

  Hal& hal_;
  StepRing* ring_;
  RingBuffer<Segment, kQueueCapacity> queue_;
  void advance(uint64_t t);  // schedules the next step of the current ramp segment after the one at t
  void take_whole_us(uint64_t base_us);  // next_due_ = base + whole µs of frac_, which keeps the rest

  Mode mode_ = Mode::Idle;
  Segment cur_;
  bool cur_positive_ = true, ramp_ = false;
  uint32_t remaining_ = 0;
  // Ramp state in 2^-44 µs, modular 64-bit values kept as 32-bit halves: an 8-bit core adds those
  // inline, where 64-bit additions and shifts are library loops.
  struct Word64 {  // 8 bytes, little-endian in memory (the AVR add64 in executor.cpp relies on it)
    uint32_t lo = 0, hi = 0;
    void set(uint64_t v) { lo = uint32_t(v); hi = uint32_t(v >> 32); }
    void add(const Word64& o) {
      lo += o.lo;
      hi += o.hi + (lo < o.lo ? 1u : 0u);
    }
  };
  Word64 v_, d_, j_, frac_;  // interval, first difference, jerk, fraction of a µs (below 2^44)
  uint64_t next_due_ = 0, last_step_us_ = 0;
  int32_t position_ = 0;
  int64_t queued_end_ = 0;
  uint32_t executed_ = 0, homing_count_ = 0;
  bool end_marked_ = false, homed_ = false, backing_off_ = false;
  uint8_t fault_ = kFaultNone;
  ExecEvent event_ = ExecEvent::None;
  ExecEvent finishing_ = ExecEvent::None;  // RunDone/JogDone to report at next_due_ (the last step's time)
  bool starving_ = false;  // step ring: the queue ran empty; UNDERRUN if no segment comes by next_due_
  uint8_t aborts_ = 0;                     // counts abort(): an APPEND checked across one is refused
  void (*check_hook_)(void*) = nullptr;
  void* check_ctx_ = nullptr;
};

}  // namespace rig
