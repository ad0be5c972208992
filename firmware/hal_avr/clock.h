// Board time base on Timer1 (16-bit, F_CPU/8 = 2 MHz, with Timer4 in lock-step for the steps: stepper.h): a 64-bit
// tick count extended by the overflow interrupt, the compare-A wake-up that runs the controller at
// Controller::next_due(), and the compare-B output that switches the camera trigger pin at an exact tick.  Timer5,
// in lock-step too, interrupts at the start of every millisecond of board time: the LED clock (main.cpp).
#pragma once
#include <stdint.h>

namespace board {

void clock_init();
uint64_t now_ticks();                 // 0.5 µs ticks since power-on; any context
inline uint64_t ticks_to_us(uint64_t t) { return t >> 1; }
uint64_t now_us();                    // µs since power-on (ticks / 2)

// Arms compare A to fire at due_us (or at most ~14 ms ahead, so the caller is woken to refresh
// the trigger edge); returns false when due_us is already (or within 8 µs) due: service it now.
bool arm_wakeup(uint64_t due_us);
void disarm_wakeup();

// Camera trigger on OC1B: schedule_edge() lets the timer hardware switch the pin to `level` at
// t_us when that lies within the timer's window (returns false otherwise); set_trigger_pin()
// sets the level by software and takes the pin back from the timer.  then_us (the opposite edge after it, or
// ~0): the compare interrupt puts it on the timer as soon as the first is out, when it is within 30 ms.
bool schedule_edge(uint64_t t_us, bool level, uint64_t then_us);
void set_trigger_pin(bool level);
bool edge_pending();  // a scheduled edge has not happened yet

// The LED clock's millisecond interrupt masked (hold) or not: main loop only.  Held, a millisecond that begins
// meanwhile is switched as soon as it is let go (the flag stays set).
void hold_led_timer(bool hold);

}  // namespace board
