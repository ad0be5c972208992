// Rig-controller firmware for a Cortex-M4 board (QEMU mps2-an386; the Nano 33 BLE class): the portable
// rig::Controller on the M4 HAL.  One context runs the controller: this loop.  Interrupts play the step ring
// (Timer1, stepper.h), fill the receive ring (UART0) and extend the board clock (Timer0).  The loop takes
// received bytes one at a time, each at its own board time, and services whatever is due between them
// (filling the step ring, trigger edges, watchdog; the LED clock has its own interrupt): bytes arriving back to back (QEMU's UART has no
// baud rate) never hold the rest up for longer than one frame's handling.  The loop never sleeps: under QEMU's
// -icount with sleep=on a sleeping CPU's virtual clock follows the PC's wall clock and, on a loaded PC,
// overshoots the step timer's deadline (steps measured 260 µs late); a board would WFI here.
#include "../src/controller.h"
#include "board.h"
#include "clock.h"
#include "m4_hal.h"
#include "uart.h"

namespace {
board::M4Hal g_hal;
rig::Controller g_ctl(g_hal, 1000);

void sync_outputs() {
  g_hal.motor_enable(g_ctl.armed() && !g_hal.estop_input());
  if (!g_ctl.trigger().running()) g_hal.trigger_idle();  // stopped (STOP, a fault): nothing left on the timer
}

// While an APPEND's segments are checked, the step ring is kept fed.
void feed_steps(void*) { g_ctl.produce_steps(board::now_us()); }
}  // namespace

// LED binary clock: SysTick at the start of every millisecond of board time (clock.cpp), above the UART and below
// the steps.  The mask worked out a millisecond ago goes out first, then the next one is worked out.
extern "C" void SysTick_Handler() {
  board::M4Hal::show_leds(g_ctl.led_next());
  g_ctl.led_tick();
}

int main() {
  g_hal.init();
  board::clock_init();
  board::uart_init();
  g_ctl.set_board_step_ceiling(board::kMaxStepRateHz);
  g_ctl.set_check_hook(feed_steps, nullptr);
  __asm volatile("cpsie i" ::: "memory");
  for (;;) {
    uint8_t b;
    if (board::uart_read(b)) {
      g_ctl.on_byte(b, board::now_us());
      if (b == 0) sync_outputs();  // a frame ended: ARM, DISARM, ESTOP change ENABLE
    }
    const uint64_t now = board::now_us(), due = g_ctl.next_due();
    if (due <= now) {
      g_ctl.service(now);
      sync_outputs();
    }
  }
}
