#include "avr_hal.h"

#include <avr/io.h>
#include <util/delay.h>

#include "board.h"
#include "clock.h"
#include "stepper.h"
#include "uart.h"

namespace board {

void AvrHal::init() {
  RIG_STEP_PORT = _BV(kEnableBit);  // driver disabled, STEP and DIR low
  RIG_STEP_DDR |= _BV(kStepBit) | _BV(kDirBit) | _BV(kEnableBit);
  RIG_IN_DDR &= uint8_t(~(_BV(kEstopBit) | _BV(kLimitBit)));
  RIG_IN_PORT |= _BV(kEstopBit) | _BV(kLimitBit);  // pull-ups
  DDRC = 0xFF;
  DDRL = 0xFF;
  PORTC = 0;
  PORTL = 0;
  ADMUX = _BV(REFS0) | kProbeAdcChannel;                              // AVcc reference
  ADCSRA = _BV(ADEN) | _BV(ADPS2) | _BV(ADPS1) | _BV(ADPS0);          // 16 MHz / 128 = 125 kHz
}

void AvrHal::set_direction(bool positive) {
  if (positive) RIG_STEP_PORT |= _BV(kDirBit);
  else RIG_STEP_PORT &= uint8_t(~_BV(kDirBit));
}

// Homing steps (run and jog steps go through the step ring and its interrupt, stepper.cpp).
void AvrHal::step_pulse(uint64_t) {
  if (estop_input()) return;  // belt and braces: the controller stops on its next look
  RIG_STEP_PORT |= _BV(kStepBit);
  _delay_us(kStepHighUs);
  RIG_STEP_PORT &= uint8_t(~_BV(kStepBit));
}

rig::StepRing* AvrHal::step_ring() { return &board::step_ring(); }
void AvrHal::start_steps() { stepper_start(); }
void AvrHal::stop_steps() { stepper_halt(); }

bool AvrHal::limit_switch() { return !(RIG_IN_PIN & _BV(kLimitBit)); }
bool AvrHal::estop_input() { return (RIG_IN_PIN & _BV(kEstopBit)) != 0; }

int32_t AvrHal::probe_adc(uint64_t) {
  ADCSRA |= _BV(ADSC);  // one conversion, 13 ADC clocks = 104 µs
  while (ADCSRA & _BV(ADSC)) {
  }
  return int32_t(ADC);
}

void AvrHal::leds(uint32_t mask) { show_leds(mask); }
void AvrHal::hold_led_timer(bool hold) { board::hold_led_timer(hold); }

void AvrHal::trigger_output(bool level, uint64_t at_us) {
  // An edge handed to OC1B (trigger_next) was switched by the timer at its exact tick, and the compare
  // interrupt holds the pin (clock.cpp): only its level is noted.  One that could not be handed over is set now
  // (late).
  trigger_level_ = level;
  if (!edge_handed(at_us)) set_trigger_pin(level);
}

void AvrHal::trigger_next(bool level, uint64_t at_us, uint64_t then_us) {
  if (edge_handed(at_us) || !schedule_edge(at_us, level, then_us)) return;
  edge_us_ = at_us;
  then_us_ = then_us;
}

void AvrHal::write(const uint8_t* data, size_t n) { uart_write(data, n); }

void AvrHal::motor_enable(bool on) {
  if (on) RIG_STEP_PORT &= uint8_t(~_BV(kEnableBit));
  else RIG_STEP_PORT |= _BV(kEnableBit);
}

void AvrHal::hard_stop() {
  motor_enable(false);
  stepper_halt();
  set_trigger_pin(false);
}

}  // namespace board
