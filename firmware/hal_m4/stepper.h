// The step path of the Cortex-M4 port (as the Mega's, FastAccelStepper-style): the executor writes step times
// into a rig::StepRing in the main loop (up to StepRing::kLeadUs ahead); the Timer1 interrupt plays them.  An
// entry holds its step's time as (2 · t_us) mod 2^16 (0.5 µs units); the interrupt turns it into the absolute
// 25 MHz board tick (relative to the step before it, or to now for the first of a batch: entries lie within
// 16 ms) and loads Timer1 with the ticks left.  Each step takes two interrupts: STEP up (the pin first, then
// the step log record), then STEP down kStepHighUs later with DIR set for the next step and Timer1 loaded
// for it.  Segment decoding, ramp arithmetic, the protocol and the watchdog stay in the main loop.
#pragma once
#include <stdint.h>

#include "../src/step_ring.h"

namespace board {

void stepper_init();
rig::StepRing& step_ring();
void stepper_start();  // arms the interrupt for the ring's next entry (the ring was idle); a past one plays at once
void stepper_halt();   // interrupt idle, STEP low (e-stop first, then the executor drops the ring)
bool stepper_running();

}  // namespace board
