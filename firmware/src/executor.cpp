#include "executor.h"

namespace rig {

namespace {

constexpr uint64_t kHalf = uint64_t(1) << (Segment::kFracBits - 1);
constexpr int64_t kVLimit = int64_t(1) << 60;  // every ramp interval is below 2^60 units (65 536 µs)

}  // namespace

// Halving a 32-bit word at a time: a shift loop on the 64-bit value took ~60 library shifts per call on an
// 8-bit core (about 0.6 ms of each ramp segment's APPEND check, four calls a segment).
unsigned bit_length(uint64_t x) {
  unsigned n = 0;
  uint32_t w = uint32_t(x >> 32);
  if (w) n = 32;
  else w = uint32_t(x);
  if (w >> 16) {
    n += 16;
    w >>= 16;
  }
  if (w >> 8) {
    n += 8;
    w >>= 8;
  }
  while (w) {
    ++n;
    w >>= 1;
  }
  return n;
}

namespace {
unsigned bitlen(uint64_t x) { return bit_length(x); }

// k · x modulo 2^64 by shift and add over k's 16 bits, in 32-bit halves: an 8-bit core has no 64-bit multiply
// (the library one took most of an APPEND's check time, which starved the step ring at 50 kHz).
uint64_t mul16(uint16_t k, uint64_t x) {
  uint32_t xl = uint32_t(x), xh = uint32_t(x >> 32), al = 0, ah = 0;
  for (; k; k = uint16_t(k >> 1)) {
    if (k & 1u) {
      al += xl;
      ah += xh + (al < xl ? 1u : 0u);
    }
    xh = (xh << 1) | ((xl & 0x80000000u) ? 1u : 0u);
    xl <<= 1;
  }
  return (uint64_t(ah) << 32) | al;
}
uint64_t mag(int64_t x) { return x < 0 ? uint64_t(0) - uint64_t(x) : uint64_t(x); }

}  // namespace

void Segment::read(const uint8_t* p) {
  steps = uint16_t(p[0] | (p[1] << 8));
  ctl = p[2];
  interval = uint32_t(p[3]) | (uint32_t(p[4]) << 8) | (uint32_t(p[5]) << 16) | (uint32_t(p[6]) << 24);
  for (int i = 0; i < 3; ++i) {
    delta[i] = p[7 + i];
    jerk[i] = p[10 + i];
  }
}

void Segment::write(uint8_t* p) const {
  p[0] = uint8_t(steps);
  p[1] = uint8_t(steps >> 8);
  p[2] = ctl;
  for (int i = 0; i < 4; ++i) p[3 + i] = uint8_t(interval >> (8 * i));
  for (int i = 0; i < 3; ++i) {
    p[7 + i] = delta[i];
    p[10 + i] = jerk[i];
  }
}

Segment Segment::plain(uint16_t steps, bool positive, uint32_t interval_us) {
  Segment s;
  s.steps = steps;
  s.ctl = positive ? kDirBit : 0;
  s.interval = interval_us;
  return s;
}

Segment Segment::make_ramp(uint16_t steps, bool positive, uint32_t interval_q16, int32_t delta24v,
                           int32_t jerk24v, uint8_t scale) {
  Segment s = plain(steps, positive, interval_q16);
  s.ctl = uint8_t(s.ctl | kRampBit | (scale & kScaleMask));
  for (int i = 0; i < 3; ++i) {
    s.delta[i] = uint8_t(uint32_t(delta24v) >> (8 * i));
    s.jerk[i] = uint8_t(uint32_t(jerk24v) >> (8 * i));
  }
  return s;
}

Result check_segment(const Segment& s, uint32_t max_step_rate_hz, uint32_t* min_interval_us) {
  auto rate_ok = [&](uint64_t interval_us) {
    return interval_us > 0 && uint64_t(max_step_rate_hz) * interval_us >= 1000000u;
  };
  if (s.ctl & Segment::kReservedBit) return kBadValue;
  if (!s.ramp()) {  // plain: whole µs, as protocol v1
    if (s.scale() != 0 || s.delta24() != 0 || s.jerk24() != 0 || s.interval == 0) return kBadValue;
    if (min_interval_us) *min_interval_us = s.interval;
    return s.steps > 0 && !rate_ok(s.interval) ? kRateLimit : kOk;
  }
  const unsigned e = s.scale();
  if (e > Segment::kMaxScale || s.steps == 0) return kBadValue;
  const int64_t v0 = int64_t(uint64_t(s.interval) << 28);
  int64_t vn = v0;
  if (s.steps >= 2) {
    // The board's products stay below 2^62 (bit lengths); the intervals are monotone and in range.
    const int64_t n = s.steps;
    const int64_t d0 = int64_t(uint64_t(int64_t(s.delta24())) << (e + 12));
    const int64_t j = int64_t(uint64_t(int64_t(s.jerk24())) << (2 * e));
    if (n >= 3 && bitlen(mag(s.jerk24())) + 2 * e + bitlen(uint64_t(n - 2)) > 62) return kBadValue;
    const int64_t last = d0 + int64_t(mul16(uint16_t(n - 2), uint64_t(j)));  // n - 2 < 2^16
    if ((d0 < 0 && last > 0) || (last < 0 && d0 > 0)) return kBadValue;
    if (mag(last) >= uint64_t(kVLimit)) return kBadValue;
    const uint64_t s2 = mag(d0) + mag(last);
    if (bitlen(s2) + bitlen(uint64_t(n - 1)) > 62) return kBadValue;
    const int64_t change = int64_t(mul16(uint16_t(n - 1), s2) / 2);
    vn = (d0 < 0 || last < 0) ? v0 - change : v0 + change;
    if (vn < 0 || vn >= kVLimit) return kBadValue;
  }
  const uint64_t shortest = uint64_t(vn < v0 ? vn : v0) >> Segment::kFracBits;
  if (min_interval_us) *min_interval_us = uint32_t(shortest);
  return rate_ok(shortest) ? kOk : kRateLimit;
}

bool Executor::rate_ok(uint32_t interval_us) const {
  return interval_us > 0 && uint64_t(max_step_rate_hz) * interval_us >= 1000000u;
}

template <typename Get>
Result Executor::append_with(Get get, size_t n, size_t* bad_index) {
  if (n > queue_.free()) { *bad_index = 0; return kQueueFull; }
  int64_t end = queue_.empty() && !moving() ? position_ : queued_end_;
  const uint8_t aborts = aborts_;
  for (size_t i = 0; i < n; ++i) {
    *bad_index = i;
    if (check_hook_) check_hook_(check_ctx_);
    const Segment s = get(i);
    const Result r = check_segment(s, max_step_rate_hz);
    if (r != kOk) return r;
    end += s.positive() ? int64_t(s.steps) : -int64_t(s.steps);
    if (!in_travel(end)) return kTravelLimit;
  }
  if (aborts != aborts_) { *bad_index = 0; return kNotArmed; }  // the run stopped while these were checked
  for (size_t i = 0; i < n; ++i) queue_.push(get(i));
  queued_end_ = end;
  return kOk;
}

Result Executor::append(const Segment* segs, size_t n, size_t* bad_index) {
  return append_with([segs](size_t i) { return segs[i]; }, n, bad_index);
}

Result Executor::append_wire(const uint8_t* wire, size_t n, size_t* bad_index) {
  return append_with(
      [wire](size_t i) {
        Segment s;
        s.read(wire + Segment::kWireBytes * i);
        return s;
      },
      n, bad_index);
}

Result Executor::clear() {
  if (moving()) return kBusy;
  queue_.clear();
  end_marked_ = false;
  queued_end_ = position_;
  return kOk;
}

Result Executor::start(uint64_t now_us) {
  if (moving()) return kBusy;
  if (queue_.empty()) return kQueueEmpty;
  mode_ = Mode::Run;
  executed_ = 0;
  load_next(now_us);
  return kOk;
}

Result Executor::jog(int32_t steps, uint32_t interval_us, uint64_t now_us) {
  if (moving()) return kBusy;
  if (steps == 0 || steps > 65535 || steps < -65535) return kBadValue;
  if (!rate_ok(interval_us)) return kRateLimit;
  if (!in_travel(int64_t(position_) + steps)) return kTravelLimit;
  cur_ = Segment::plain(uint16_t(steps > 0 ? steps : -steps), steps > 0, interval_us);
  cur_positive_ = steps > 0;
  ramp_ = false;
  remaining_ = cur_.steps;
  if (!ring_) hal_.set_direction(cur_positive_);  // a step ring carries the direction with each step
  next_due_ = now_us + interval_us;
  mode_ = Mode::Jog;
  return kOk;
}

Result Executor::home(uint64_t now_us) {
  if (moving()) return kBusy;
  if (!rate_ok(homing_interval_us)) return kRateLimit;
  queue_.clear();
  homed_ = false;
  backing_off_ = false;
  homing_count_ = 0;
  mode_ = Mode::Home;
  hal_.set_direction(false);
  next_due_ = now_us + homing_interval_us;
  return kOk;
}

void Executor::abort() {
  if (ring_) {  // steps in the board's step ring but not played never happened
    hal_.stop_steps();
    uint32_t n = 0;
    position_ -= ring_->pending(&n);
    executed_ -= n;
    ring_->tail = ring_->head;
  }
  ++aborts_;
  finishing_ = ExecEvent::None;
  starving_ = false;
  mode_ = Mode::Idle;
  queue_.clear();
  end_marked_ = false;
  remaining_ = 0;
  queued_end_ = position_;
}

void Executor::fault(uint8_t code) {
  abort();
  fault_ = code;
  event_ = ExecEvent::Fault;
}

void Executor::do_step(uint64_t t) {
  hal_.step_pulse(t);
  position_ += cur_positive_ ? 1 : -1;
  ++executed_;
  last_step_us_ = t;
}

void Executor::load_next(uint64_t base_us) {
  if (queue_.pop(cur_)) {
    remaining_ = cur_.steps;
    cur_positive_ = cur_.positive();
    ramp_ = cur_.ramp();
    if (cur_.steps && !ring_) hal_.set_direction(cur_positive_);  // ring entries carry it
    if (!ramp_) {
      next_due_ = base_us + cur_.interval;
      return;
    }
    const unsigned e = cur_.scale();
    v_.set(uint64_t(cur_.interval) << 28);
    d_.set(uint64_t(int64_t(cur_.delta24())) << (e + 12));
    j_.set(uint64_t(int64_t(cur_.jerk24())) << (2 * e));
    frac_.set(kHalf);  // round half up: t_k = S + floor((2^43 + v_1 + ... + v_k) / 2^44)
    frac_.add(v_);
    take_whole_us(base_us);
    return;
  }
  if (end_marked_) {
    end_marked_ = false;
    finish(ExecEvent::RunDone, base_us);
  } else if (ring_) {
    // The ring still plays steps until base_us: the host has until then to send more (as without a ring).
    starving_ = true;
    next_due_ = base_us;
  } else {
    fault(kFaultUnderrun);
  }
}

void Executor::finish(ExecEvent e, uint64_t at_us) {
  if (!ring_) {  // steps were played when due: over now
    mode_ = Mode::Idle;
    queued_end_ = position_;
    event_ = e;
    return;
  }
  finishing_ = e;  // steps still in the board's ring: over when the last one is due
  next_due_ = at_us;
}

uint64_t Executor::next_due() const {
  if (mode_ == Mode::Idle) return kNever;
  if (starving_) return queue_.empty() && !end_marked_ ? next_due_ : 0;
  if (finishing_ != ExecEvent::None || mode_ == Mode::Home || !ring_) return next_due_;
  return next_due_ > StepRing::kLeadUs ? next_due_ - StepRing::kLeadUs : 0;
}

// The ramp part of fill_ring(), out of line so the plain loop keeps its registers (inlined, it made the plain
// loop spill to the stack and fall behind at 50 kHz).  Returns the steps written; t, last and h move on.
__attribute__((noinline)) uint32_t Executor::fill_ramp(StepRing& r, uint8_t& h, uint32_t& t, uint32_t& last,
                                                      uint32_t cap, uint32_t rem, uint32_t horizon, uint32_t now32,
                                                      uint16_t dir) {
  uint32_t n = 0;
#if defined(__AVR__)
  (void)now32;
#else
  constexpr int32_t kStartAheadUs = 200;
#endif
#if defined(__AVR__)
    // The same loop in assembly, up to 64 steps a call (the Mega port's ramp_fill.S: sums in registers).
    RampBatch b;
    static_assert(sizeof(Word64) == 8, "Word64 is the 64-bit little-endian word RampBatch copies");
    __builtin_memcpy(b.v, &v_, 8);
    __builtin_memcpy(b.d, &d_, 8);
    __builtin_memcpy(b.j, &j_, 8);
    __builtin_memcpy(b.f, &frac_, 8);
    b.t = t;
    b.horizon = horizon;
    b.ring = r.tick;
    b.head = &r.head;
    b.h = h;
    b.dir = uint8_t(dir);
    while (n < cap) {
      const uint32_t chunk = cap - n < 64u ? cap - n : 64u;
      b.n_left = uint8_t(chunk);
      b.stop_last = n + chunk == rem;
      rig_ramp_fill(&b);
      n += b.written;
      if (b.written && b.stop_last && b.n_left == 0) last = b.t;  // the segment's last step
      if (!r.running && r.tail != r.head) hal_.start_steps();
      if (b.written < chunk || b.stop_last) break;
    }
    t = b.t;
    h = b.h;
    __builtin_memcpy(&v_, b.v, 8);
    __builtin_memcpy(&d_, b.d, 8);
    __builtin_memcpy(&frac_, b.f, 8);
#else
    constexpr unsigned kHiBits = Segment::kFracBits - 32;
    while (n < cap && int32_t(t - horizon) <= 0) {
      r.tick[h] = uint16_t(uint16_t(uint16_t(t) << 1) | dir);
      h = uint8_t((h + 1) & StepRing::kMask);
      r.head = h;
      // An idle ring is started at once for a step comfortably ahead; one that ran dry (this loop behind the
      // steps) only when the batch is in, so the interrupt then plays the late steps back to back instead of
      // stopping and being restarted for each.
      if (!r.running && int32_t(t - now32) > kStartAheadUs) hal_.start_steps();
      last = t;
      ++n;
      if (n == rem) break;  // the segment's last step: no next interval
      v_.add(d_);
      d_.add(j_);
      frac_.add(v_);
      t += frac_.hi >> kHiBits;
      frac_.hi &= (uint32_t(1) << kHiBits) - 1;
    }
#endif
  return n;
}

// The hot loop of the fast step path: per step one ring entry and the next time (plain: + the interval;
// ramp: the three fixed-point additions), in 32 bits (times modulo 2^32 µs within one call).  The travel
// limit and the ring's room bound the loop count once, before it.
void Executor::fill_ring(uint64_t now_us) {
  if (ramp_) fill_ring_as<true>(now_us);
  else fill_ring_as<false>(now_us);
}

// One instance per segment kind: the plain loop compiled without the ramp call keeps its variables in
// registers (with it, the same source fell behind at 50 kHz on the AVR).
template <bool kRamp>
void Executor::fill_ring_as(uint64_t now_us) {
  StepRing& r = *ring_;
  const uint32_t horizon = uint32_t(now_us) + StepRing::kLeadUs;
  const uint32_t t0 = uint32_t(next_due_);
  const bool up = cur_positive_;
  const uint16_t dir = up ? 1u : 0u;
  const uint32_t rem = remaining_;
  const int32_t to_limit = up ? travel_max - position_ : position_ - travel_min;
  const uint32_t travel_cap = to_limit > 0 ? uint32_t(to_limit) : 0u;
  const uint8_t room = r.room();
  uint32_t cap = rem < travel_cap ? rem : travel_cap;
  if (room < cap) cap = room;
  uint32_t t = t0, last = t0, n = 0;
  uint8_t h = r.head;
  const uint32_t now32 = uint32_t(now_us);
  constexpr int32_t kStartAheadUs = 200;
  if (!kRamp) {  // a constant: each instance keeps one branch
    const uint32_t iv = cur_.interval;
    while (n < cap && int32_t(t - horizon) <= 0) {
      r.tick[h] = uint16_t(uint16_t(uint16_t(t) << 1) | dir);
      h = uint8_t((h + 1) & StepRing::kMask);
      r.head = h;
      // An idle ring is started at once for a step comfortably ahead; one that ran dry (this loop behind the
      // steps) only when the batch is in, so the interrupt then plays the late steps back to back instead of
      // stopping and being restarted for each.
      if (!r.running && int32_t(t - now32) > kStartAheadUs) hal_.start_steps();
      last = t;
      t += iv;
      ++n;
    }
  } else {
    // Copies: the plain loop's h, t and last must not have their address taken (they would live on the stack).
    uint8_t rh = h;
    uint32_t rt = t, rl = last;
    n = fill_ramp(r, rh, rt, rl, cap, rem, horizon, now32, dir);
    h = rh;
    t = rt;
    last = rl;
  }
  if (!r.running && r.tail != r.head) hal_.start_steps();
  remaining_ = rem - n;
  position_ += up ? int32_t(n) : -int32_t(n);
  executed_ += n;
  if (n) last_step_us_ += uint32_t(last - uint32_t(last_step_us_));
  next_due_ += uint32_t(t - t0);
  // Stopped at the travel limit with steps left that are due: the next one would leave the travel.
  if (n == travel_cap && travel_cap < rem && travel_cap < room && int32_t(t - horizon) <= 0) fault(kFaultTravel);
}

void Executor::advance(uint64_t t) {
  v_.add(d_);  // modular: the true values of the intervals played stay in range (check_segment)
  d_.add(j_);
  frac_.add(v_);
  take_whole_us(t);
}

void Executor::take_whole_us(uint64_t base_us) {
  constexpr unsigned kHiBits = Segment::kFracBits - 32;  // fraction bits in the upper word
  next_due_ = base_us + (frac_.hi >> kHiBits);
  frac_.hi &= (uint32_t(1) << kHiBits) - 1;
}

void Executor::service(uint64_t now_us) {
  if (mode_ == Mode::Idle) return;
  // Run and jog steps go to the board's step ring up to its lead ahead; homing steps read the limit switch,
  // so they are stepped when due.
  const bool to_ring = ring_ && mode_ != Mode::Home;
  const uint64_t horizon = to_ring ? now_us + StepRing::kLeadUs : now_us;
  while (mode_ != Mode::Idle) {
    if (finishing_ != ExecEvent::None) {
      if (next_due_ > now_us) return;
      mode_ = Mode::Idle;
      queued_end_ = position_;
      event_ = finishing_;
      finishing_ = ExecEvent::None;
      return;
    }
    if (starving_) {
      if (queue_.empty() && !end_marked_) {
        if (next_due_ <= now_us) fault(kFaultUnderrun);
        return;
      }
      starving_ = false;
      load_next(next_due_);
      continue;
    }
    if (next_due_ > horizon) return;
    const uint64_t t = next_due_;
    if (mode_ == Mode::Home) {
      if (!backing_off_) {
        if (hal_.limit_switch()) {
          backing_off_ = true;
          position_ = -int32_t(homing_backoff_steps);
          cur_positive_ = true;
          hal_.set_direction(true);
          remaining_ = homing_backoff_steps;
        } else if (++homing_count_ > homing_max_steps) {
          fault(kFaultHoming);
          return;
        } else {
          cur_positive_ = false;
          do_step(t);
        }
      } else if (remaining_ > 0) {
        do_step(t);
        --remaining_;
      }
      if (backing_off_ && remaining_ == 0) {
        mode_ = Mode::Idle;
        homed_ = true;
        position_ = 0;
        queued_end_ = 0;
        event_ = ExecEvent::HomeDone;
        return;
      }
      next_due_ = t + homing_interval_us;
      continue;
    }
    if (cur_.steps == 0) {  // dwell segment ends now
      load_next(t);
      continue;
    }
    if (to_ring) {
      // Filled in batches of at least kBatch: a main-loop visit costs as much as tens of ring entries.
      if (ring_->running && ring_->room() < StepRing::kBatch) return;
      fill_ring(now_us);
      if (mode_ == Mode::Idle || remaining_ > 0) return;  // a fault, the horizon or a full ring
      if (mode_ == Mode::Jog) finish(ExecEvent::JogDone, last_step_us_);
      else load_next(last_step_us_);
      continue;
    }
    const int32_t next_pos = position_ + (cur_positive_ ? 1 : -1);
    if (next_pos < travel_min || next_pos > travel_max) {
      fault(kFaultTravel);
      return;
    }
    do_step(t);
    if (--remaining_ > 0) {
      if (ramp_) advance(t);
      else next_due_ = t + cur_.interval;
    } else if (mode_ == Mode::Jog) {
      finish(ExecEvent::JogDone, t);
    } else {
      load_next(t);
    }
  }
}

}  // namespace rig
