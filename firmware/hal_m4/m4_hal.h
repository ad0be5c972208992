// rig::Hal on the Cortex-M4 port (QEMU mps2-an386): STEP/DIR/ENABLE and the camera trigger on GPIO0, every
// output change also written to a pin log (uart.h), LEDs on the FPGA I/O block, the protocol on UART0.  Run
// and jog steps go through the step ring and the Timer1 interrupt (stepper.h); homing steps are pulsed when due.
#pragma once
#include <stdint.h>

#include "../src/hal.h"

namespace board {

class M4Hal : public rig::Hal {
 public:
  void init();
  void set_direction(bool positive) override;
  void step_pulse(uint64_t now_us) override;
  bool limit_switch() override;
  bool estop_input() override;
  int32_t probe_adc(uint64_t now_us) override;
  void leds(uint32_t mask) override;
  bool leds_on_timer() const override { return true; }  // SysTick's millisecond interrupt (main.cpp)
  void hold_led_timer(bool hold) override;
  static void show_leds(uint32_t mask);  // the LED outputs (+ pin log), from the LED clock's interrupt
  void trigger_output(bool level, uint64_t now_us) override;
  void trigger_next(bool level, uint64_t at_us, uint64_t then_us) override;  // onto the dual timer (once per edge)
  void trigger_idle();  // the train has stopped: nothing left on the timer, the line low
  void write(const uint8_t* data, size_t n) override;
  rig::StepRing* step_ring() override;
  void start_steps() override;
  void stop_steps() override;

  void motor_enable(bool on);  // driver ENABLE (active low on the pin), logged on change

 private:
  bool edge_handed(uint64_t at_us) const { return at_us == edge_us_ || at_us == then_us_; }
  bool dir_ = false, enabled_ = false;
  uint64_t edge_us_ = ~uint64_t(0), then_us_ = ~uint64_t(0);  // the trigger edges handed to the timer last
  uint32_t leds_ = 0;
};

}  // namespace board
