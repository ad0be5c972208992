#include "probe_stream.h"

#include "messages.h"
#include "protocol.h"

namespace rig {

Result ProbeStream::start(uint64_t now_us, uint16_t rate_hz, uint8_t mask, uint8_t board_channels) {
  const uint8_t all = board_channels >= kMaxChannels ? uint8_t((1u << kMaxChannels) - 1u)
                                                     : uint8_t((1u << board_channels) - 1u);
  if (rate_hz == 0 || rate_hz > kMaxRateHz || mask == 0 || (mask & ~all) != 0) return kBadValue;
  mask_ = mask;
  n_channels_ = 0;
  for (uint8_t c = 0; c < kMaxChannels; ++c) n_channels_ += (mask >> c) & 1u;
  period_us_ = (1000000u + rate_hz / 2u) / rate_hz;
  next_us_ = now_us + period_us_;
  batch_n_ = 0;
  active_ = true;
  return kOk;
}

void ProbeStream::flush(EventSink& sink) {
  if (batch_n_ == 0) return;
  uint8_t head[kHeaderBytes];
  put_u64(head, batch_first_us_);
  put_u32(head + 8, period_us_);
  head[12] = mask_;
  head[13] = batch_n_;
  sink.send_event(kEvtProbeSamples, head, kHeaderBytes, batch_, 2u * batch_n_ * n_channels_);
  batch_n_ = 0;
}

void ProbeStream::stop(EventSink& sink) {
  if (!active_) return;
  flush(sink);
  active_ = false;
}

void ProbeStream::service(uint64_t now_us, Hal& hal, EventSink& sink) {
  while (active_ && next_us_ <= now_us) {
    if (batch_n_ == 0) batch_first_us_ = next_us_;
    uint8_t* out = batch_ + 2u * batch_n_ * n_channels_;
    for (uint8_t c = 0; c < kMaxChannels; ++c) {
      if (!((mask_ >> c) & 1u)) continue;
      int32_t v = hal.probe_adc_channel(c, next_us_);
      v = v < 0 ? 0 : (v > 65535 ? 65535 : v);
      put_u16(out, uint16_t(v));
      out += 2;
    }
    next_us_ += period_us_;
    if (++batch_n_ == kBatch) flush(sink);
  }
}

}  // namespace rig
