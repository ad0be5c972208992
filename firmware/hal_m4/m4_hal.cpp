#include "m4_hal.h"

#include "board.h"
#include "clock.h"
#include "gpio.h"
#include "stepper.h"
#include "uart.h"

namespace board {

uint32_t g_gpio_out = kEnableBit;  // driver disabled at power-on

void M4Hal::init() {
  reg(kGpio0 + kGpioDataOut) = g_gpio_out;
  stepper_init();
}

// Homing steps (run and jog steps carry their direction in the step ring).
void M4Hal::set_direction(bool positive) {
  dir_ = positive;
  if (positive) gpio_write(kDirBit, 0);
  else gpio_write(0, kDirBit);
}

void M4Hal::step_pulse(uint64_t) {
  if (estop_input()) return;  // belt and braces: the controller stops on its next look
  gpio_write(kStepBit, 0);
  const uint64_t t = now_ticks();
  pinlog('S', dir_ ? 1 : 0, 0, t);
  wait_until_tick(t + kStepHighUs * kTicksPerUs);
  gpio_write(0, kStepBit);
}

rig::StepRing* M4Hal::step_ring() { return &board::step_ring(); }
void M4Hal::start_steps() { stepper_start(); }
void M4Hal::stop_steps() { stepper_halt(); }

bool M4Hal::limit_switch() { return (reg(kGpio0 + kGpioData) & kLimitBit) != 0; }
bool M4Hal::estop_input() { return (reg(kGpio0 + kGpioData) & kEstopBit) != 0; }

// The MPS2 has no ADC: a fixed mid-scale reading (the nRF52840's SAADC would be read here).
int32_t M4Hal::probe_adc(uint64_t) { return 2048; }

void M4Hal::leds(uint32_t mask) {
  if (mask == leds_) return;
  leds_ = mask;
  show_leds(mask);
}

void M4Hal::show_leds(uint32_t mask) {
  reg(kFpgaIoLed) = mask & 0x3u;  // the MPS2's two user LEDs show the lowest bits
  pinlog('L', 0, uint16_t(mask), now_ticks());
}

void M4Hal::hold_led_timer(bool hold) { board::hold_led_timer(hold); }

void M4Hal::trigger_output(bool level, uint64_t) {
  if (level) gpio_write(kTriggerBit, 0);
  else gpio_write(0, kTriggerBit);
  pinlog('T', level ? 1 : 0, 0, now_ticks());
}

void M4Hal::write(const uint8_t* data, size_t n) { uart_write(data, n); }

void M4Hal::motor_enable(bool on) {
  if (on == enabled_) return;
  enabled_ = on;
  if (on) gpio_write(0, kEnableBit);
  else gpio_write(kEnableBit, 0);
  pinlog('E', on ? 1 : 0, 0, now_ticks());
}

}  // namespace board
