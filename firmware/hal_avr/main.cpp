// Rig-controller firmware for the Arduino Mega 2560: the portable rig::Controller on the AVR HAL.
//
// Steps: the controller hands each step to the step ring up to 12 ms ahead (stepper.h); the Timer4 compare
// interrupt plays them, the compare match itself raising STEP at the exact tick.
// Concurrency: the controller runs in the main loop only, through pump(): for received bytes, and when the Timer1
// compare-A wake-up (armed at Controller::next_due(): filling the step ring, trigger edges, watchdog, calibration
// samples) or the e-stop pin interrupt has woken it.  Every interrupt handler is short (tens of cycles), so none
// holds another back for long, and the LED clock's (Timer5, every millisecond of board time) is never late by more
// than a few µs, however long the controller is busy (at the 50 kHz peaks it refills the step ring for ms on end).
// pump() runs with interrupts on, so the UART keeps receiving while a frame is handled.
// The e-stop interrupt cuts the motor current, stops the step interrupt and drops the trigger line in
// hardware first; the controller then records the fault (and drops the step ring).
#include <avr/interrupt.h>
#include <avr/io.h>
#include <avr/sleep.h>

#include "../src/controller.h"
#include "avr_hal.h"
#include "board.h"
#include "clock.h"
#include "uart.h"

namespace {

board::AvrHal g_hal;
rig::Controller g_ctl(g_hal);
// An interrupt asks the main loop for a pump() (the wake-up compare, the e-stop): a bit of GPIOR0, an I/O register
// that sbi/cbi set and clear in one instruction (no RAM, no read-modify-write race).
constexpr uint8_t kWakeBit = 0;
inline bool wake_asked() { return (GPIOR0 & _BV(kWakeBit)) != 0; }

// Outputs that follow the controller's state after every visit: the driver's ENABLE and the next
// camera-trigger edge, handed to the timer so the pin switches at its exact tick.
void sync_outputs() {
  board::AvrHal::motor_enable(g_ctl.armed() && !g_hal.estop_input());
  const rig::Trigger& tr = g_ctl.trigger();
  if (!tr.running()) {
    if (board::edge_pending() || g_hal.trigger_level() || (PINB & _BV(board::kTriggerBit))) {
      board::set_trigger_pin(false);
    }
    g_hal.forget_edge();
    return;
  }
  // Normally handed over already, as soon as the controller knew it (Hal::trigger_next); else now.
  const uint64_t te = tr.next_due();
  if (g_hal.edge_handed(te)) return;
  const bool rise = !g_hal.trigger_level();
  g_hal.trigger_next(rise, te, rise ? tr.next_fall() : rig::Trigger::kNever);
}

void work() {
  for (;;) {
    // Received bytes are taken on every pass, not only on entry: while steps come closer together than
    // the wake-up margin plus a visit's cost (5 kHz and up), this loop never returns between them, and a
    // frame read only on entry waited for the motion to end (heartbeats unseen: WATCHDOG; APPENDs unseen:
    // UNDERRUN).
    uint8_t b;
    if (board::uart_rx_ready()) {  // one board time for the bytes taken in this pass (reading it costs ~20 µs)
      const uint64_t at = board::now_us();
      while (board::uart_read(b)) g_ctl.on_byte(b, at);
    }
    const uint64_t due = g_ctl.next_due();
    const uint64_t now = board::now_us();
    if (due <= now) {
      // Steps go to the step ring (stepper.h) up to its lead; while it is full this loop spins here, the
      // step interrupt taking a step out every interval.
      g_ctl.service(now);
      sync_outputs();
      continue;
    }
    sync_outputs();
    if (due == rig::Controller::kNever) {
      board::disarm_wakeup();
      return;
    }
    if (board::arm_wakeup(due)) return;
    while (board::now_us() < due) {  // due within a few µs: wait here rather than sleep
    }
  }
}

// While an APPEND's segments are checked (ms on this core), the step ring is kept fed and the next trigger edge
// handed to the timer (a pulse's fall is due 2 ms after its rise at 100 fps).
void feed_steps(void*) {
  g_ctl.produce_steps(board::now_us());
  sync_outputs();
}

// Runs the controller (main loop only; see the file comment).
void pump() {
  GPIOR0 &= uint8_t(~_BV(kWakeBit));
  board::disarm_wakeup();
  work();
}

}  // namespace

// The wake-up compare only wakes the main loop, which runs the controller (pump() re-arms or disarms it): one
// instruction, SREG untouched, so nothing is saved (the step interrupt waits ~10 cycles at most).
ISR(TIMER1_COMPA_vect, ISR_NAKED) {
  asm volatile("sbi %[gpior], %[bit] \n\t"
               "reti" ::[gpior] "I"(_SFR_IO_ADDR(GPIOR0)),
               [bit] "I"(kWakeBit));
}

ISR(INT4_vect) {  // e-stop input, any edge
  if (g_hal.estop_input()) board::AvrHal::hard_stop();
  GPIOR0 |= _BV(kWakeBit);
}

// LED binary clock: Timer5 at the start of every millisecond of board time (clock.cpp).  The mask worked out a
// millisecond ago goes to the LEDs first, then the next one is worked out (rig::LedClock::tick, 32-bit adds).
// Interrupts on at once (ISR_NOBLOCK): the step interrupt waits for the vector jump only.
ISR(TIMER5_COMPA_vect, ISR_NOBLOCK) {
  board::AvrHal::show_leds(g_ctl.led_next());
  g_ctl.led_tick();
}

// Stack painting for the simulator's high-water check (firmware/hal_avr/simavr): runs after the
// stack pointer is set (.init2) and before .data/.bss are filled (.init4); uses no stack itself.
extern "C" {
extern uint8_t __bss_end;
void paint_stack() __attribute__((naked, used, section(".init3")));
void paint_stack() {
  for (uint8_t* p = &__bss_end; p < reinterpret_cast<uint8_t*>(SP); ++p) *p = 0xC5;
}
}

int main() {
  g_hal.init();
  g_ctl.set_board_step_ceiling(board::kMaxStepRateHz);
  g_ctl.set_check_hook(feed_steps, nullptr);
  board::clock_init();
  board::uart_init();
  EICRB = (EICRB & uint8_t(~(_BV(ISC41) | _BV(ISC40)))) | _BV(ISC40);  // INT4 on any edge
  EIFR = _BV(INTF4);
  EIMSK |= _BV(INT4);
  set_sleep_mode(SLEEP_MODE_IDLE);
  sei();
  pump();  // wake-ups from t = 0
  for (;;) {
    cli();
    if (!wake_asked() && !board::uart_rx_ready()) {
      sleep_enable();
      sei();
      sleep_cpu();  // any interrupt wakes (sei; sleep: none is missed between the test and the sleep)
      sleep_disable();
    }
    sei();
    if (wake_asked() || board::uart_rx_ready()) pump();
  }
}
