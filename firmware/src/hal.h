// Thin hardware abstraction: everything the rig logic touches on a board.  Time is not read from
// the HAL; the caller passes now_us (a hardware timer on a board, simulated time in the simulator).
#pragma once
#include <cstddef>
#include <cstdint>

#include "step_ring.h"

namespace rig {

class Hal {
 public:
  virtual ~Hal() = default;
  virtual void set_direction(bool positive) = 0;
  virtual void step_pulse(uint64_t now_us) = 0;       // one micro-step on the motor axis
  virtual bool limit_switch() = 0;                    // home limit switch active
  virtual bool estop_input() = 0;                     // emergency stop input active
  virtual int32_t probe_adc(uint64_t now_us) = 0;     // wave-probe reading, ADC counts
  // Probe streaming (PROBE_STREAM): how many probe ADC channels the board has, and channel ch's reading
  // (0 .. 65535 counts) for board time now_us.  The defaults: one channel, the probe_adc() probe.
  virtual uint8_t probe_channels() { return 1; }
  virtual int32_t probe_adc_channel(uint8_t ch, uint64_t now_us) { return ch == 0 ? probe_adc(now_us) : 0; }
  virtual void leds(uint32_t mask) = 0;               // LED binary clock outputs, bit i = LED i
  // LED binary clock on a board timer: a board whose interrupt at the start of every millisecond of board time
  // writes Controller::led_next() to its LEDs and then calls Controller::led_tick() returns true here; the
  // controller then never calls leds(), and masks that interrupt (hold_led_timer(true) .. (false)) around the
  // few lines that change or read its LED clock.  The defaults: no such timer, the controller calls leds() when
  // each millisecond is due.
  virtual bool leds_on_timer() const { return false; }
  virtual void hold_led_timer(bool hold) { (void)hold; }
  virtual void trigger_output(bool level, uint64_t now_us) = 0;  // camera trigger line
  // The camera trigger's next edge (level at at_us) and, when known, the one after it (the opposite level at
  // then_us; ~0 when not), told as soon as they are known: a board with output-compare hardware hands them to its
  // timer at once, so they come at their exact ticks however long the loop is away meanwhile (the default:
  // nothing; the board switches the line in trigger_output when an edge is due).
  virtual void trigger_next(bool level, uint64_t at_us, uint64_t then_us) {
    (void)level;
    (void)at_us;
    (void)then_us;
  }
  virtual void write(const uint8_t* data, size_t n) = 0;         // serial out

  // Timed step output (the Mega's fast step path): a board whose timer interrupt plays steps from a StepRing
  // returns it here; the executor then writes run and jog steps into it up to StepRing::kLeadUs ahead instead
  // of calling step_pulse() when they are due (homing steps still go through step_pulse, when due).
  // start_steps() arms the interrupt for the ring's next entry when it was idle; stop_steps() disarms it
  // (STEP low) before the executor drops what is left.  The defaults: a board that steps when called.
  virtual StepRing* step_ring() { return nullptr; }
  virtual void start_steps() {}
  virtual void stop_steps() {}
};

}  // namespace rig
