#include "trigger.h"

namespace rig {

namespace {

// Smallest prescaler p1 = PSC + 1 in [lo, 65536] that divides prod with ARR + 1 = prod / p1 in [2, 65536]; 0 if
// none.  Divisors d are walked up to sqrt(prod): a valid small d is the answer at once (every cofactor is larger);
// otherwise the cofactors prod / d shrink as d grows, so the last valid one is the smallest.  32-bit arithmetic
// only (an 8-bit core divides 64-bit numbers very slowly).
uint32_t smallest_prescaler(uint32_t prod, uint32_t lo) {
  uint32_t best = 0;
  for (uint32_t d = 1; d <= 65535u && d * d <= prod; ++d) {
    if (prod % d != 0) continue;
    const uint32_t e = prod / d;
    if (d >= lo && e >= 2 && e <= 65536u) return d;
    if (e >= lo && e <= 65536u && d >= 2) best = e;
  }
  return best;
}

}  // namespace

Result compute_trigger(uint32_t clk_hz, uint32_t fps_millihz, uint32_t width_us, TriggerTiming& out) {
  if (clk_hz == 0 || fps_millihz == 0 || width_us == 0) return kBadValue;
  // The error of a period depends only on the product P = (PSC+1)(ARR+1): |fps * P - clk * 1000|.  Walk the
  // products outwards from the ideal one in order of error; the first that factors into two 16-bit registers is
  // the closest rate, and of its factorisations the smallest PSC (finest resolution).  When the two sides tie,
  // both are factored and the smaller PSC wins (equal PSC: the larger product, i.e. ARR + 1 rounded half up).
  const uint64_t target = uint64_t(clk_hz) * 1000u;
  const uint64_t ideal = target / fps_millihz;  // floor: products below and above it bracket the ideal
  const uint64_t kMaxProd = uint64_t(65536u) * 65536u;
  if (ideal >= kMaxProd) return kBadValue;  // slower than the registers can count
  uint64_t below = ideal, above = ideal + 1;
  const auto err = [&](uint64_t prod) {
    const uint64_t v = prod * fps_millihz;
    return v > target ? v - target : target - v;
  };
  bool found = false;
  while (!found && (below >= 2 || above < kMaxProd)) {
    const bool use_below = below >= 2 && (above >= kMaxProd || err(below) <= err(above));
    const bool use_above = above < kMaxProd && (below < 2 || err(above) <= err(below));
    uint32_t p_below = 0, p_above = 0;
    if (use_below) {
      const uint32_t prod = uint32_t(below);
      p_below = smallest_prescaler(prod, uint32_t((below + 65535u) / 65536u));
      --below;
    }
    if (use_above) {
      const uint32_t prod = uint32_t(above);
      p_above = smallest_prescaler(prod, uint32_t((above + 65535u) / 65536u));
      ++above;
    }
    if (p_below == 0 && p_above == 0) continue;
    const bool take_above = p_above != 0 && (p_below == 0 || p_above <= p_below);
    const uint64_t prod = take_above ? above - 1 : below + 1;
    const uint32_t p1 = take_above ? p_above : p_below;
    out.psc = p1 - 1u;
    out.arr = uint32_t(prod / p1) - 1u;
    found = true;
  }
  if (!found) return kBadValue;
  const uint64_t tick_hz_num = clk_hz;  // ticks per second = clk / (PSC+1)
  const uint64_t p1 = uint64_t(out.psc) + 1u;
  const uint64_t wt = (uint64_t(width_us) * tick_hz_num + p1 * 500000u) / (p1 * 1000000u);
  if (wt < 1 || wt > out.arr) return kBadValue;  // pulse must be shorter than the period
  out.width_ticks = uint32_t(wt);
  const uint64_t period_clk = p1 * (uint64_t(out.arr) + 1u);
  out.actual_millihz = (uint64_t(clk_hz) * 1000u + period_clk / 2) / period_clk;
  return kOk;
}

Result Trigger::configure(uint32_t clk_hz, uint32_t fps_millihz, uint32_t width_us, uint8_t enable,
                          uint32_t max_pulses) {
  if (running_) return kBusy;
  if (enable > kNow) return kBadValue;
  TriggerTiming t;
  if (enable != kOff) {
    const Result r = compute_trigger(clk_hz, fps_millihz, width_us, t);
    if (r != kOk) return r;
    // Edge times are kept in 32-bit µs per period (start()): a frame at least every 71 minutes.
    if ((uint64_t(t.psc) + 1u) * (uint64_t(t.arr) + 1u) * 1000000u / clk_hz > 0xFFFFFFFFu) return kBadValue;
  }
  timing_ = t;
  clk_hz_ = clk_hz;
  enable_ = enable;
  max_pulses_ = max_pulses;
  return kOk;
}

void Trigger::next_pulse() {
  ++pulses_;
  rise_us_ += period_q_;
  rem_ += period_r_;
  if (rem_ >= clk_hz_) {
    rem_ -= clk_hz_;
    ++rise_us_;
  }
}

void Trigger::start(uint64_t now_us) {
  if (enable_ == kOff) return;
  running_ = true;
  high_ = false;
  pulses_ = 0;
  t0_ = now_us;
  next_edge_ = now_us;
  const uint64_t p1 = uint64_t(timing_.psc) + 1u;
  const uint64_t period = p1 * (uint64_t(timing_.arr) + 1u) * 1000000u;
  const uint64_t width = uint64_t(timing_.width_ticks) * p1 * 1000000u;
  period_q_ = uint32_t(period / clk_hz_);
  period_r_ = uint32_t(period % clk_hz_);
  width_q_ = uint32_t(width / clk_hz_);
  width_r_ = uint32_t(width % clk_hz_);
  rise_us_ = 0;
  rem_ = 0;
}

void Trigger::stop(Hal& hal) {
  if (high_) hal.trigger_output(false, next_edge_);
  running_ = false;
  high_ = false;
}

void Trigger::service(uint64_t now_us, Hal& hal) {
  while (running_ && next_edge_ <= now_us) {
    if (!high_) {
      hal.trigger_output(true, next_edge_);
      high_ = true;
      next_edge_ = edge_time(true);
    } else {
      hal.trigger_output(false, next_edge_);
      high_ = false;
      next_pulse();
      if (max_pulses_ && pulses_ >= max_pulses_) running_ = false;
      else next_edge_ = edge_time(false);
    }
    // After a fall the next rise and the fall after it are handed over together: the main loop then has a whole
    // period, not only the pulse width, to come back (a ring refill at 50 kHz keeps it away for ms).
    if (running_) hal.trigger_next(!high_, next_edge_, high_ ? kNever : edge_time(true));
  }
}

}  // namespace rig
