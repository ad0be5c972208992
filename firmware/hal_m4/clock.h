// Board time on the CMSDK Timer0 (a 32-bit down-counter at SYSCLK = 25 MHz): it reloads every 2^27 µs exactly
// (RELOAD = 25 · 2^27 − 1), so board µs = wraps · 2^27 + elapsed ticks / 25 with 32-bit arithmetic only.
#pragma once
#include <stdint.h>

namespace board {

constexpr uint32_t kTicksPerUs = 25;
void clock_init();
uint64_t now_ticks();  // 25 MHz ticks since power-on; any context
uint64_t now_us();     // µs since power-on
// Busy-waits until board tick `t` (short waits only: the step pulse width).
void wait_until_tick(uint64_t t);

// Cortex-M interrupt mask (PRIMASK) save / restore around a few register accesses.
inline uint32_t irq_save() {
  uint32_t m;
  __asm volatile("mrs %0, primask\n cpsid i" : "=r"(m)::"memory");
  return m;
}
inline void irq_restore(uint32_t m) { __asm volatile("msr primask, %0" ::"r"(m) : "memory"); }
void nvic_enable(int irq, uint8_t priority);

// BASEPRI raised to `level` (never lowered: BASEPRI_MAX) / put back: interrupts of that priority and less urgent
// wait, the more urgent ones (the steps, the clock's wrap) do not.
inline uint32_t basepri_raise(uint32_t level) {
  uint32_t old;
  __asm volatile("mrs %0, basepri\n msr basepri_max, %1" : "=&r"(old) : "r"(level) : "memory");
  return old;
}
inline void basepri_restore(uint32_t old) { __asm volatile("msr basepri, %0" ::"r"(old) : "memory"); }

// LED clock: SysTick interrupts at the start of every millisecond of board time (started with Timer0, at the same
// 25 MHz); its handler is in main.cpp.  Held (main loop only), a millisecond that begins meanwhile stays pending
// and is switched as soon as it is let go.
void hold_led_timer(bool hold);

}  // namespace board
