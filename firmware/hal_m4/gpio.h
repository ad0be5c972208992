// GPIO0 outputs (STEP, DIR, ENABLE, trigger) through one shadow copy: QEMU does not model the MPS2's GPIO (a
// read gives 0), and the step interrupt and the main loop each change their own bits of the same register.
#pragma once
#include <stdint.h>

#include "board.h"
#include "clock.h"

namespace board {

extern uint32_t g_gpio_out;
inline uint32_t gpio_out() { return g_gpio_out; }
// From the step interrupt (the highest priority: nothing preempts it).
inline void gpio_write_isr(uint32_t set, uint32_t clear) {
  g_gpio_out = (g_gpio_out | set) & ~clear;
  reg(kGpio0 + kGpioDataOut) = g_gpio_out;
}
// From the main loop.
inline void gpio_write(uint32_t set, uint32_t clear) {
  const uint32_t m = irq_save();
  gpio_write_isr(set, clear);
  irq_restore(m);
}

}  // namespace board
