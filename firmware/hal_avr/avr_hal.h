// rig::Hal on the Arduino Mega 2560: timed step output (stepper.h), dir/enable outputs, limit and e-stop inputs, the probe
// ADC, the LED binary clock ports, the camera trigger line (OC1B) and UART0.
#pragma once
#include <avr/io.h>
#include <stdint.h>

#include "../src/hal.h"

namespace board {

class AvrHal : public rig::Hal {
 public:
  void init();
  void set_direction(bool positive) override;
  void step_pulse(uint64_t now_us) override;
  bool limit_switch() override;
  bool estop_input() override;
  int32_t probe_adc(uint64_t now_us) override;
  void leds(uint32_t mask) override;
  bool leds_on_timer() const override { return true; }  // Timer5's millisecond interrupt (main.cpp)
  void hold_led_timer(bool hold) override;
  // The LED ports: bits 0..7 PORTC, 8..15 PORTL (bits 16.. have no LED on this board).
  static void show_leds(uint32_t mask) {
    PORTC = uint8_t(mask);
    PORTL = uint8_t(mask >> 8);
  }
  void trigger_output(bool level, uint64_t now_us) override;
  void trigger_next(bool level, uint64_t at_us, uint64_t then_us) override;  // onto OC1B now (once per edge)
  bool edge_handed(uint64_t at_us) const { return at_us == edge_us_ || at_us == then_us_; }
  void forget_edge() { edge_us_ = then_us_ = ~uint64_t(0); }  // the train stopped: none handed over
  void write(const uint8_t* data, size_t n) override;
  rig::StepRing* step_ring() override;
  void start_steps() override;
  void stop_steps() override;

  // Driver ENABLE (active low on the pin); off = motor current off, no step reaches the shaft.
  static void motor_enable(bool on);
  // Immediate hardware stop (e-stop interrupt): motor current off, trigger line low.
  static void hard_stop();
  bool trigger_level() const { return trigger_level_; }

 private:
  bool trigger_level_ = false;
  uint64_t edge_us_ = ~uint64_t(0), then_us_ = ~uint64_t(0);  // the trigger edges handed to OC1B last

};

}  // namespace board
