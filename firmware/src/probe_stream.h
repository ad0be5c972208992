// Probe streaming (issue 13 item 4): the probe ADC channels sampled at a fixed period on board time and
// sent as EVT_PROBE_SAMPLES frames of up to kBatch sample sets (firmware/PROTOCOL.md "Probe streaming").
// Sample k of a stream is taken at t0 + k * period_us (t0 = the command's board time + one period);
// period_us = round(1e6 / rate_hz), so the actual rate is 1e6 / period_us (the response reports both).
// The schedule is kept in whole microseconds by addition only (no 64-bit division on an 8-bit core).
#pragma once
#include <cstdint>

#include "hal.h"
#include "probe_cal.h"

// Channels a frame's buffer holds (the Mega build: 1, RAM is short; every other build: 4).
#ifndef RIG_PROBE_MAX_CHANNELS
#define RIG_PROBE_MAX_CHANNELS 4
#endif

namespace rig {

class ProbeStream {
 public:
  static constexpr uint64_t kNever = ~uint64_t(0);
  static constexpr uint8_t kMaxChannels = RIG_PROBE_MAX_CHANNELS;
  static constexpr uint8_t kBatch = 16;         // sample sets per frame (each set: every enabled channel)
  static constexpr uint16_t kMaxRateHz = 2000;  // per channel
  static constexpr uint8_t kHeaderBytes = 14;   // u64 first_us, u32 period_us, u8 mask, u8 n

  // Starts (or restarts) a stream: rate 1..kMaxRateHz, mask a non-empty subset of the board's channels.
  Result start(uint64_t now_us, uint16_t rate_hz, uint8_t mask, uint8_t board_channels);
  // Ends the stream; samples not sent yet go out in a last (short) frame.
  void stop(EventSink& sink);
  void service(uint64_t now_us, Hal& hal, EventSink& sink);
  uint64_t next_due() const { return active_ ? next_us_ : kNever; }
  bool active() const { return active_; }
  uint64_t first_us() const { return next_us_; }
  uint32_t period_us() const { return period_us_; }

 private:
  void flush(EventSink& sink);

  bool active_ = false;
  uint8_t mask_ = 0, n_channels_ = 0, batch_n_ = 0;
  uint32_t period_us_ = 0;
  uint64_t next_us_ = 0, batch_first_us_ = 0;
  uint8_t batch_[2u * kBatch * kMaxChannels] = {};  // u16 LE counts, sample-major (s0c0 s0c1 … s1c0 …)
};

}  // namespace rig
