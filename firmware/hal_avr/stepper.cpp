#include "stepper.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <stddef.h>

#include "board.h"

namespace board {
namespace {
using rig::StepRing;
constexpr uint16_t kHighTicks = uint16_t(kStepHighUs * kTimer1TicksPerUs);
// A compare value closer than this to TCNT4 when loaded may be passed before it is armed: the step is
// played at the first safe tick instead (late).  Also leaves the pulse before it time to end.
constexpr int16_t kMinAheadTicks = int16_t(kHighTicks + 6);

}  // namespace
}  // namespace board

// The ring has a plain C name: the interrupt below is written in assembly.
extern "C" {
rig::StepRing rig_step_ring;
}

namespace board {
namespace {
StepRing& g_ring = rig_step_ring;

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

// The step interrupt, in assembly (the C++ version spent 144 cycles a step saving registers; this one ~70).
//   STEP up (first instruction, ~10 cycles after the match: response, vector jump, sbi)
//   tail = (tail + 1) & mask; if tail == head: interrupt off, running = 0
//   else: e = tick[tail]; OCR4A = e & ~1, or TCNT4 + kMinAheadTicks when that is already (nearly) past
//   STEP down at least kStepHighUs after it rose (both paths are padded to >= 48 cycles), DIR = bit 0 of e.
// Registers: r24-r27, r30, r31 and SREG are saved; nothing is called.
static_assert(offsetof(StepRing, tick) == 0, "tick[] first");
static_assert(StepRing::kMask == 0xFF, "256 entries: the byte index wraps by itself below");
static_assert(kStepHighUs == 3 && F_CPU == 16000000UL, "48-cycle pulse below");
ISR(TIMER4_COMPA_vect, ISR_NAKED) {
  asm volatile(
      "sbi %[port], %[step]        \n\t"
      "push r24                    \n\t"
      "in r24, __SREG__            \n\t"
      "push r24                    \n\t"
      "push r25                    \n\t"
      "push r26                    \n\t"
      "push r27                    \n\t"
      "push r30                    \n\t"
      "push r31                    \n\t"
      "lds r24, rig_step_ring+%[tail] \n\t"
      "inc r24                     \n\t"
      "sts rig_step_ring+%[tail], r24 \n\t"
      "lds r25, rig_step_ring+%[head] \n\t"
      "cp r24, r25                 \n\t"
      "breq 3f                     \n\t"
      // e = tick[tail] -> r24:r25
      "mov r30, r24                \n\t"
      "ldi r31, 0                  \n\t"
      "lsl r30                     \n\t"
      "rol r31                     \n\t"
      "subi r30, lo8(-(rig_step_ring)) \n\t"
      "sbci r31, hi8(-(rig_step_ring)) \n\t"
      "ld r24, Z                   \n\t"
      "ldd r25, Z+1                \n\t"
      // want = e & ~1 -> r26:r27; x = TCNT4 - want + K -> r30:r31; x > 0: late, want = x + want
      "movw r26, r24               \n\t"
      "andi r26, 0xFE              \n\t"
      "lds r30, %[tcntl]           \n\t"
      "lds r31, %[tcnth]           \n\t"
      "sub r30, r26                \n\t"
      "sbc r31, r27                \n\t"
      "subi r30, lo8(-(%[k]))      \n\t"
      "sbci r31, hi8(-(%[k]))      \n\t"
      "breq 1f                     \n\t"
      "brlt 1f                     \n\t"
      "add r26, r30                \n\t"
      "adc r27, r31                \n\t"
      "1:                          \n\t"
      "sts %[ocrh], r27            \n\t"
      "sts %[ocrl], r26            \n\t"
      // >= 48 cycles since sbi on this path: pad a little for safety
      "ldi r30, 3                  \n\t"
      "2: dec r30                  \n\t"
      "brne 2b                     \n\t"
      "cbi %[port], %[step]        \n\t"
      "sbrc r24, 0                 \n\t"
      "sbi %[port], %[dir]         \n\t"
      "sbrs r24, 0                 \n\t"
      "cbi %[port], %[dir]         \n\t"
      "rjmp 4f                     \n\t"
      // ring empty: interrupt off, running = 0, STEP down after the pulse time
      "3: lds r24, %[timsk]        \n\t"
      "andi r24, %[notie]          \n\t"
      "sts %[timsk], r24           \n\t"
      "clr r24                     \n\t"
      "sts rig_step_ring+%[running], r24 \n\t"
      "ldi r30, 10                 \n\t"
      "5: dec r30                  \n\t"
      "brne 5b                     \n\t"
      "cbi %[port], %[step]        \n\t"
      "4:                          \n\t"
      "pop r31                     \n\t"
      "pop r30                     \n\t"
      "pop r27                     \n\t"
      "pop r26                     \n\t"
      "pop r25                     \n\t"
      "pop r24                     \n\t"
      "out __SREG__, r24           \n\t"
      "pop r24                     \n\t"
      "reti                        \n\t" ::[port] "I"(_SFR_IO_ADDR(RIG_STEP_PORT)),
      [step] "I"(kStepBit), [dir] "I"(kDirBit), [tail] "i"(offsetof(StepRing, tail)),
      [head] "i"(offsetof(StepRing, head)), [running] "i"(offsetof(StepRing, running)),
      [tcntl] "i"(_SFR_MEM_ADDR(TCNT4L)), [tcnth] "i"(_SFR_MEM_ADDR(TCNT4H)), [ocrl] "i"(_SFR_MEM_ADDR(OCR4AL)),
      [ocrh] "i"(_SFR_MEM_ADDR(OCR4AH)), [timsk] "i"(_SFR_MEM_ADDR(TIMSK4)), [notie] "i"(uint8_t(~_BV(OCIE4A))),
      [k] "i"(kMinAheadTicks));
}
