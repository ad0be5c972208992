// The Mega's fast step path (FastAccelStepper-style): the executor writes step times into a rig::StepRing in
// the main loop (up to StepRing::kLeadUs ahead); the Timer4 compare-A interrupt plays them.  Timer4 counts in
// lock-step with the board clock (Timer1, F_CPU/8 = 2 MHz, both started together in clock_init), so a step due
// at board time t_us matches at Timer4 tick 2·t_us (mod 2^16), the ring entry's value.  The interrupt raises
// STEP as its first act, loads the next entry's compare value, ends the pulse after kStepHighUs and sets DIR
// for the next step: nothing else.  Segment decoding, ramp arithmetic, protocol and watchdog stay in the main
// loop.
#pragma once
#include <stdint.h>

#include "../src/step_ring.h"

namespace board {

rig::StepRing& step_ring();
void stepper_start();  // arms the interrupt for the ring's next entry (the ring was idle); a past one plays at once
void stepper_halt();   // interrupt off, STEP low (e-stop first, then the executor drops the ring)

}  // namespace board
