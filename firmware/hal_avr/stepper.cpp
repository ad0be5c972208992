#include "stepper.h"

#include <avr/interrupt.h>
#include <avr/io.h>

#include "board.h"

namespace board {
namespace {
using rig::StepRing;
constexpr uint16_t kHighTicks = uint16_t(kStepHighUs * kTimer1TicksPerUs);
// A compare value closer than this to TCNT4 when loaded may be passed before it is armed: the step is
// played at the first safe tick instead (late).  Also leaves the pulse before it time to end.
constexpr int16_t kMinAheadTicks = int16_t(kHighTicks + 6);

StepRing g_ring;

inline void dir_pin(uint16_t e) {
  if (e & 1u) RIG_STEP_PORT |= _BV(kDirBit);
  else RIG_STEP_PORT &= uint8_t(~_BV(kDirBit));
}

// Loads compare A with `tick`, or with the first safe tick when `tick` is too close or past.
inline void load_compare(uint16_t tick) {
  const uint16_t now = TCNT4;
  if (int16_t(tick - now) < kMinAheadTicks) tick = uint16_t(now + kMinAheadTicks);
  OCR4A = tick;
}
}  // namespace

StepRing& step_ring() { return g_ring; }

void stepper_start() {
  const uint8_t sreg = SREG;
  cli();
  if (!g_ring.running && g_ring.tail != g_ring.head) {
    const uint16_t e = g_ring.tick[g_ring.tail];
    dir_pin(e);
    load_compare(uint16_t(e & 0xFFFEu));
    TIFR4 = _BV(OCF4A);
    TIMSK4 |= _BV(OCIE4A);
    g_ring.running = true;
  }
  SREG = sreg;
}

void stepper_halt() {
  const uint8_t sreg = SREG;
  cli();
  TIMSK4 &= uint8_t(~_BV(OCIE4A));
  g_ring.running = false;
  RIG_STEP_PORT &= uint8_t(~_BV(kStepBit));
  SREG = sreg;
}

}  // namespace board

using namespace board;

// A step is due: STEP up first — in the vector itself, before any register is saved, so the edge comes a
// fixed ~0.6 µs after the match — then the next compare value, STEP down kStepHighUs after the edge (the
// register saves count towards it), and DIR for the next step.
extern "C" void __vector_step_body() __attribute__((signal, used));
ISR(TIMER4_COMPA_vect, ISR_NAKED) {
  asm volatile("sbi %0, %1" ::"I"(_SFR_IO_ADDR(RIG_STEP_PORT)), "I"(kStepBit));
  asm volatile("jmp __vector_step_body");
}

extern "C" void __vector_step_body() {
  const uint16_t edge = OCR4A;  // the match tick; STEP rose a few cycles after it
  const uint8_t t = uint8_t((g_ring.tail + 1) & StepRing::kMask);
  g_ring.tail = t;
  const bool more = t != g_ring.head;
  uint16_t e = 0;
  if (more) {
    e = g_ring.tick[t];
    load_compare(uint16_t(e & 0xFFFEu));
  } else {
    TIMSK4 &= uint8_t(~_BV(OCIE4A));
    g_ring.running = false;
  }
  while (uint16_t(TCNT4 - edge) < kHighTicks) {
  }
  RIG_STEP_PORT &= uint8_t(~_BV(kStepBit));
  if (more) dir_pin(e);
}
