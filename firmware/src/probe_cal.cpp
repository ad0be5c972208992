#include "probe_cal.h"

#include "messages.h"
#include "protocol.h"

namespace rig {

Result ProbeCal::start(uint64_t now_us, Executor& ex) {
  if (active() || ex.moving()) return kBusy;
  if (step_um <= 0 || n_up < 0 || n_down < 0 || n_up2 < 0 || points() > 255 || move_ms <= 0 ||
      dwell_ms <= 0 || sample_hz <= 0 || steps_per_mm <= 0)
    return kBadValue;
  const int64_t steps_x1000 = int64_t(step_um) * steps_per_mm;
  if (steps_x1000 % 1000 != 0 || steps_x1000 / 1000 > 65535) return kBadValue;  // whole micro-steps
  steps_ = int32_t(steps_x1000 / 1000);
  interval_us_ = uint32_t(int64_t(move_ms) * 1000 / steps_);
  if (interval_us_ == 0 || uint64_t(ex.max_step_rate_hz) * interval_us_ < 1000000u) return kRateLimit;
  n_samples_ = uint32_t(int64_t(dwell_ms) * sample_hz / 1000);
  if (n_samples_ == 0) return kBadValue;
  // The whole path must stay inside the soft travel limits.
  start_pos_ = ex.position();
  int64_t p = start_pos_, lo = p, hi = p;
  for (int32_t m = 0; m < points() - 1; ++m) {
    p += int64_t(move_dir(m)) * steps_;
    lo = p < lo ? p : lo;
    hi = p > hi ? p : hi;
  }
  if (lo < ex.travel_min || hi > ex.travel_max) return kTravelLimit;
  point_ = 0;
  move_ = 0;
  ex_ = &ex;
  begin_dwell(now_us);
  return kOk;
}

void ProbeCal::begin_dwell(uint64_t t_us) {
  phase_ = Phase::Dwell;
  dwell_t0_ = t_us;
  sample_ = 0;
  batch_first_ = 0;
  batch_n_ = 0;
  pos_um_ = int32_t(int64_t(ex_->position() - start_pos_) * 1000 / steps_per_mm);
}

void ProbeCal::on_move_done(uint64_t t_us, Executor& ex) {
  if (phase_ != Phase::Move) return;
  ex_ = &ex;
  ++point_;
  begin_dwell(t_us);
}

uint64_t ProbeCal::next_due() const {
  if (phase_ != Phase::Dwell) return kNever;
  if (sample_ < n_samples_)
    return dwell_t0_ + (uint64_t(sample_) * 2u + 1u) * 1000000u / (2u * uint64_t(sample_hz));
  return dwell_t0_ + uint64_t(dwell_ms) * 1000u;
}

void ProbeCal::flush(EventSink& sink) {
  if (batch_n_ == 0) return;
  uint8_t p[8];
  p[0] = uint8_t(point_);
  put_u32(p + 1, uint32_t(pos_um_));
  put_u16(p + 5, uint16_t(batch_first_));
  p[7] = batch_n_;
  sink.send_event(kEvtCalSamples, p, sizeof(p), batch_, 4u * batch_n_);
  batch_first_ += batch_n_;
  batch_n_ = 0;
}

void ProbeCal::service(uint64_t now_us, Executor& ex, Hal& hal, EventSink& sink) {
  while (phase_ == Phase::Dwell && next_due() <= now_us) {
    const uint64_t t = next_due();
    if (sample_ < n_samples_) {
      put_u32(batch_ + 4 * batch_n_++, uint32_t(channel == 0 ? hal.probe_adc(t) : hal.probe_adc_channel(channel, t)));
      ++sample_;
      if (batch_n_ == kBatch) flush(sink);
      continue;
    }
    flush(sink);  // dwell over
    if (point_ + 1 >= points()) {
      phase_ = Phase::Idle;
      uint8_t p[1] = {uint8_t(points())};
      sink.send_event(kEvtCalDone, p, 1);
      return;
    }
    const Result r = ex.jog(move_dir(move_) * steps_, interval_us_, t);
    ++move_;
    if (r != kOk) {
      phase_ = Phase::Idle;
      ex.fault(kFaultTravel);
      return;
    }
    phase_ = Phase::Move;
  }
}

}  // namespace rig
