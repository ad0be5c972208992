#include "clock.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board.h"

namespace board {
namespace {
volatile uint32_t g_overflows = 0;
constexpr uint16_t kMarginTicks = 16;      // 8 µs: an edge closer than this is set by software
// A wake-up closer than 32 µs is waited for in the loop: arming it takes 64-bit arithmetic that on
// this core outlasted 8 µs, and a compare value already passed fires one timer period (32.8 ms) late.
// (The 32.8 ms late steps first blamed on this were lost overflows under simavr: see clear_flags().)
constexpr uint16_t kWakeMarginTicks = 64;
constexpr uint16_t kMaxAheadTicks = 28000;  // 14 ms: longest sleep between controller visits
volatile bool g_edge_armed = false;  // an edge is on OC1B and has not come yet (the compare interrupt clears it)
volatile bool g_then_armed = false;  // the compare interrupt puts g_then_tick on OC1B next (schedule_edge)
volatile uint16_t g_then_tick = 0;

// A trigger edge has just been switched by the compare hardware (the OC1B interrupt, interrupts off): the next one
// goes on the compare when the main loop handed both over (schedule_edge's then_us), else the pin is held at its
// new level by PORTB6 and the compare disconnected until the main loop hands over the next edge.  (simavr 1.6
// matches a half-written 16-bit OCR1B at once, hence the compare off while it is written; the chip writes it whole.
// simavr 1.6 also applies the PWM rule at a Timer1 overflow in every mode: "set on match" clears the pin there.
// Held by PORTB6 between edges, the pin is safe from it, except in the µs between an edge and this interrupt:
// a 2 µs dip seen once in 680 edges under simavr; upstream simavr limits the rule to PWM modes, as the chip does.)
inline __attribute__((always_inline)) void edge_out() {
  if (int16_t(uint16_t(TCNT1 - OCR1B)) < 0) return;  // not reached: simavr's match on a half-written OCR1B below
  // PORTB6 takes the level the edge set, so the pin keeps it when the compare is disconnected.
  const bool high = (TCCR1A & _BV(COM1B0)) != 0;
  if (high) PORTB |= _BV(kTriggerBit);
  else PORTB &= uint8_t(~_BV(kTriggerBit));
  TCCR1A &= uint8_t(~(_BV(COM1B1) | _BV(COM1B0)));
  // Once more, now that the pin follows PORTB6 (on the chip a no-op): under simavr an overflow between the edge and
  // the line above flipped the pin (the PWM rule), and simavr drives a pin again only when its PORT bit is written.
  // Seen when the overflow came in the very cycle of the first write: a 2 ms pulse cut to 2.6 µs.
  if (high) PORTB |= _BV(kTriggerBit);
  else PORTB &= uint8_t(~_BV(kTriggerBit));
  if (g_then_armed) {  // the pulse's other edge follows on the same compare: the opposite action
    OCR1B = g_then_tick;
    TCCR1A |= uint8_t(_BV(COM1B1) | (high ? 0 : _BV(COM1B0)));
    g_then_armed = false;
    return;
  }
  TIMSK1 &= uint8_t(~_BV(OCIE1B));
  g_edge_armed = false;
}

// Clears the Timer1 compare flag(s) `flags` (interrupts off).  A pending overflow is counted here and its
// flag cleared along with them (on the chip that is what the overflow interrupt would have done), because
// simavr 1.6 clears every Timer1 flag on any TIFR1 write: an overflow pending at the write was lost, the
// 64-bit board clock fell one timer period (32.8 ms) behind for good, and the step due next came 32.8 ms
// late (the "wake-up race" of the first port; seen in an instruction trace of the image under simavr).
// Not within 8 µs of the wrap, so no overflow can fall between the flag test and the write.
void clear_flags(uint8_t flags) {
  while (TCNT1 >= 0xFFF0u) {
  }
  if (TIFR1 & _BV(TOV1)) {
    g_overflows = g_overflows + 1;
    flags |= _BV(TOV1);
  }
  // The same for a trigger edge just out whose interrupt has not run yet (interrupts are off here): its work is
  // done now (under simavr the write would drop it, and the pulse's other edge would never be put on the timer).
  if (!(flags & _BV(OCF1B)) && (TIFR1 & _BV(OCF1B)) && (TIMSK1 & _BV(OCIE1B))) {
    edge_out();
    flags |= _BV(OCF1B);
  }
  TIFR1 = flags;
}
}  // namespace

void clock_init() {
  // Timer1 (board clock), Timer4 (step timer, stepper.h) and Timer5 (LED clock) count the same 2 MHz ticks from the
  // same instant: the prescaler is held in reset (TSM) while they are set up, then all start together.
  GTCCR = _BV(TSM) | _BV(PSRSYNC);
  TCCR1A = 0;                 // normal mode, OC1A/OC1B disconnected (TCCR4A: stepper_init, normal mode)
  TCCR1B = _BV(CS11);         // clk/8
  TCCR4B = _BV(CS41);
  // Timer5 in CTC mode (TOP = OCR5A): it counts board ticks modulo 1 ms, so its compare flag is set as TCNT5 goes
  // from TOP to 0, at the start of every millisecond of board time; OC5A-C stay disconnected (PORTL is LEDs).
  TCCR5A = 0;
  OCR5A = uint16_t(1000u * kTimer1TicksPerUs - 1u);
  TCCR5B = _BV(WGM52) | _BV(CS51);
  TCNT1 = 0;
  TCNT4 = 0;
  TCNT5 = 0;
  GTCCR = 0;
  TIFR1 = _BV(TOV1) | _BV(OCF1A) | _BV(OCF1B);
  TIMSK1 = _BV(TOIE1);
  TIFR5 = _BV(OCF5A);
  TIMSK5 = _BV(OCIE5A);  // the LED clock's interrupt (main.cpp)
  DDRB |= _BV(kTriggerBit);
  PORTB &= uint8_t(~_BV(kTriggerBit));
}

// Interrupts on at once (the step interrupt must not wait behind the 32-bit add): only the main loop reads the count
// (now_ticks, clear_flags), and it cannot run before this handler is done.
ISR(TIMER1_OVF_vect, ISR_NOBLOCK) { g_overflows = g_overflows + 1; }

// Interrupts on for the register saves (the step interrupt, Timer4, must not wait behind this one), off for the work.
ISR(TIMER1_COMPB_vect, ISR_NOBLOCK) {
  ATOMIC_BLOCK(ATOMIC_FORCEON) { edge_out(); }
}

// The 64-bit value is put together from 16-bit words: avr-gcc calls a library loop for 64-bit shifts.
uint64_t now_ticks() {
  uint16_t t;
  uint32_t o;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    t = TCNT1;
    o = g_overflows;
    if ((TIFR1 & _BV(TOV1)) && t < 0x8000u) ++o;  // wrapped, overflow interrupt not yet run
  }
  union {
    uint64_t v;
    uint16_t w[4];
  } u;
  u.w[0] = t;
  u.w[1] = uint16_t(o);
  u.w[2] = uint16_t(o >> 16);
  u.w[3] = 0;
  return u.v;
}

uint64_t now_us() {
  union {
    uint64_t v;
    uint32_t w[2];
  } u;
  u.v = now_ticks();
  u.w[0] = (u.w[0] >> 1) | ((u.w[1] & 1u) ? 0x80000000u : 0u);  // ticks / 2, no 64-bit shift
  u.w[1] >>= 1;
  return u.v;
}

// The 64-bit arithmetic is done with interrupts on (it takes ~20 µs on this core, which the step interrupt
// must not wait for); inside the atomic part only 16-bit register work.
bool arm_wakeup(uint64_t due_us) {
  const uint64_t due = due_us * kTimer1TicksPerUs;
  const uint64_t now = now_ticks();
  if (due <= now + kWakeMarginTicks) return false;
  const uint16_t at = uint16_t(due - now > kMaxAheadTicks ? now + kMaxAheadTicks : due);
  while (TCNT1 >= 0xFFF0u) {  // clear_flags() waits out the wrap; not with interrupts off
  }
  bool armed = false;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    TIMSK1 &= uint8_t(~_BV(OCIE1A));
    OCR1A = at;
    clear_flags(_BV(OCF1A));  // a match from now on sets the flag again, and the interrupt follows
    // If TCNT1 has reached the compare value meanwhile, the match would only come one timer period
    // (32.8 ms) later: the caller services now instead.  at - TCNT1 < 28000 ticks: 16 bits suffice.
    if (int16_t(uint16_t(at - TCNT1)) > 4) {
      TIMSK1 |= _BV(OCIE1A);
      armed = true;
    }
  }
  return armed;
}

void disarm_wakeup() {
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { TIMSK1 &= uint8_t(~_BV(OCIE1A)); }
}

bool schedule_edge(uint64_t t_us, bool level, uint64_t then_us) {
  const uint64_t at = t_us * kTimer1TicksPerUs;
  const uint64_t now = now_ticks();
  if (!(at > now + kMarginTicks + 32 && at - now < 0xF000u)) return false;  // 16 µs for the lines below
  const uint64_t then = then_us * kTimer1TicksPerUs;
  const bool chain = then_us != ~uint64_t(0) && then > at + 4 * kMarginTicks && then - at < 0xF000u;
  while (TCNT1 >= 0xFFF0u) {
  }
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    OCR1B = uint16_t(at);
    clear_flags(_BV(OCF1B));
    // COM1B1:0 = 10 clear / 11 set OC1B on compare match B.
    TCCR1A = uint8_t((TCCR1A & ~(_BV(COM1B1) | _BV(COM1B0))) | _BV(COM1B1) | (level ? _BV(COM1B0) : 0));
    TIMSK1 |= _BV(OCIE1B);  // the compare interrupt below takes the pin back once the edge is out
    g_then_tick = uint16_t(then);
    g_then_armed = chain;
    g_edge_armed = true;
  }
  return true;
}

bool edge_pending() {
  bool p;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { p = g_edge_armed && !(TIFR1 & _BV(OCF1B)); }
  return p;
}

void hold_led_timer(bool hold) {
  // Only the main loop changes TIMSK5 (interrupt handlers never do): no read-modify-write race.
  if (hold) TIMSK5 &= uint8_t(~_BV(OCIE5A));
  else TIMSK5 |= _BV(OCIE5A);  // a millisecond begun meanwhile left its flag set: its interrupt follows at once
}

void set_trigger_pin(bool level) {
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
    if (level) PORTB |= _BV(kTriggerBit);
    else PORTB &= uint8_t(~_BV(kTriggerBit));
    TCCR1A &= uint8_t(~(_BV(COM1B1) | _BV(COM1B0)));  // pin follows PORTB6 again
    TIMSK1 &= uint8_t(~_BV(OCIE1B));
    g_then_armed = false;
    g_edge_armed = false;
  }
}

}  // namespace board
