// The step queue of a board with timed step output (the Mega's fast step path, FastAccelStepper-style): the
// executor, in the main loop, writes each step's time here up to kLeadUs ahead; the board's compare interrupt
// takes them out and pulses STEP at those times (stepper.cpp of the Mega and Cortex-M4 ports).  One producer, one
// consumer; the indices are single bytes, so each side's update is atomic on an 8-bit core, and with 256 entries
// they wrap by themselves.  256 rather than 128: at 50 kHz the Mega's main loop is away longer than 2.5 ms now and then (an
// APPEND checked, then a HEARTBEAT answered), which emptied a 128-entry ring (steps 2.8 ms late).
#pragma once
#include <cstdint>

namespace rig {

struct StepRing {
  static constexpr uint16_t kSize = 256;  // 512 B; 5.1 ms of steps at 50 kHz
  static constexpr uint8_t kMask = uint8_t(kSize - 1);
  static constexpr uint8_t kBatch = 32;       // the executor refills once this many entries are free
  static constexpr uint32_t kLeadUs = 12000;  // < 16.4 ms: a 16-bit tick (0.5 µs) is never ambiguous
  // Entry: (2 · t_us) mod 2^16 — the step's tick of a 2 MHz timer, always even — with the direction in bit 0.
  static uint16_t entry(uint32_t t_us, bool positive) { return uint16_t(uint16_t(t_us << 1) | (positive ? 1u : 0u)); }

  uint16_t tick[kSize] = {};
  volatile uint8_t head = 0, tail = 0;  // the consumer plays tick[tail] next; head == tail: empty
  volatile bool running = false;        // the consumer is armed (else the producer starts it)

  uint8_t room() const { return uint8_t(kMask - uint8_t((head - tail) & kMask)); }
  // Signed sum of the queued steps (+1 a positive step); count gets how many.
  int32_t pending(uint32_t* count) const {
    int32_t sum = 0;
    uint32_t n = 0;
    for (uint8_t t = tail, h = head; t != h; t = uint8_t((t + 1) & kMask), ++n) sum += (tick[t] & 1u) ? 1 : -1;
    *count = n;
    return sum;
  }
};

}  // namespace rig
