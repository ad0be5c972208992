// LED binary clock (firmware/PROTOCOL.md, "LED binary clock"): bits 0..ms_bits-1 carry the millisecond within the
// second (0..999) of board time, the next s_bits the whole seconds modulo 2^s_bits.
//
// LedClock keeps the count by adding milliseconds (32-bit work, no division but in set()), and always has the mask
// of the millisecond after the one shown worked out (next()).  A board with a spare timer interrupt at the start of
// every millisecond of board time (the Mega: Timer5, in its port's main.cpp) writes next() to its LEDs first thing and
// then calls tick(); elsewhere the controller does the same from its loop when each millisecond is due.
#pragma once
#include <cstdint>

namespace rig {

inline uint32_t led_mask_of(uint32_t ms, uint32_t s, uint8_t ms_bits, uint8_t s_bits) {
  const uint32_t ms_mask = ms_bits >= 32 ? ~uint32_t(0) : (uint32_t(1) << ms_bits) - 1u;
  const uint32_t s_mask = s_bits >= 32 ? ~uint32_t(0) : (uint32_t(1) << s_bits) - 1u;
  return (ms & ms_mask) | (ms_bits >= 32 ? 0u : (s & s_mask) << ms_bits);
}

inline uint32_t led_mask(uint64_t now_us, uint8_t ms_bits, uint8_t s_bits) {
  return led_mask_of(uint32_t((now_us / 1000u) % 1000u), uint32_t(now_us / 1000000u), ms_bits, s_bits);
}

class LedClock {
 public:
  static constexpr uint8_t kMaxMsBits = 10;  // 0..999 fit; SET_CONFIG refuses more

  // The bit split (ms_bits <= kMaxMsBits, ms_bits + s_bits <= 32); the count goes on.
  void configure(uint8_t ms_bits, uint8_t s_bits) {
    ms_bits_ = ms_bits;
    s_bits_ = s_bits;
    ms_mask_ = uint16_t((1u << ms_bits) - 1u);
    next_ = after(ms_, s_);
  }
  // Counts from the millisecond that board time now_us lies in (divides: once, not every millisecond).
  void set(uint64_t now_us) {
    const uint64_t ms_total = now_us / 1000u;
    ms_ = uint16_t(ms_total % 1000u);
    s_ = uint32_t(ms_total / 1000u);
    next_ = after(ms_, s_);
  }
  // The millisecond next() was worked out for has begun: it is the one shown now, and next() the one after it.
  // Within a second only the millisecond bits change (one more, or 0 where they wrap); the whole mask is worked
  // out once a second.
  void tick() {
    if (++ms_ == 1000u) {
      ms_ = 0;
      ++s_;
    }
    if (ms_ != 999u) next_ = (next_ & ~uint32_t(ms_mask_)) | ((ms_ + 1u) & ms_mask_);
    else next_ = led_mask_of(0, s_ + 1u, ms_bits_, s_bits_);
  }
  uint32_t mask() const { return led_mask_of(ms_, s_, ms_bits_, s_bits_); }  // the millisecond shown
  uint32_t next() const { return next_; }                                     // the one after it
  uint8_t ms_bits() const { return ms_bits_; }
  uint8_t s_bits() const { return s_bits_; }
  bool enabled() const { return ms_bits_ + s_bits_ > 0; }

 private:
  uint32_t after(uint16_t ms, uint32_t s) const {
    return ms == 999u ? led_mask_of(0, s + 1u, ms_bits_, s_bits_) : led_mask_of(ms + 1u, s, ms_bits_, s_bits_);
  }
  uint32_t s_ = 0;         // whole seconds of the millisecond shown
  uint32_t next_ = 1;      // mask of the millisecond after it (10 / 6 bits, board time 0: 1)
  uint16_t ms_ = 0;        // the millisecond shown, within its second
  uint16_t ms_mask_ = 0x3FF;
  uint8_t ms_bits_ = 10, s_bits_ = 6;
};

}  // namespace rig
