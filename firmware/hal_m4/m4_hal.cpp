#include "m4_hal.h"

#include "board.h"
#include "clock.h"
#include "gpio.h"
#include "stepper.h"
#include "uart.h"

namespace board {

uint32_t g_gpio_out = kEnableBit;  // driver disabled at power-on

namespace {
// The camera trigger's edges on the dual timer (M4Hal::trigger_next): the next one and, when known, the one after
// it (the opposite level).  The main loop changes them only with the trigger interrupt held (BASEPRI).
uint64_t g_edge_tick = 0, g_then_tick = 0;
bool g_edge_level = false, g_edge_armed = false, g_then_armed = false, g_line_high = false;
// The timer aims this far ahead of the edge; the interrupt then waits for the exact tick (its entry and the clock
// reads take ~1 µs under QEMU's 32 ns an instruction).
constexpr uint32_t kTriggerAimTicks = 5 * kTicksPerUs;

inline void trigger_arm(uint64_t at) {
  const uint64_t now = now_ticks(), aim = at - kTriggerAimTicks;
  reg(kDualTimer + kDtLoad) = aim > now + 1 ? uint32_t(aim - now) : 1u;
}

void trigger_line(bool level) {
  if (level) gpio_write(kTriggerBit, 0);
  else gpio_write(0, kTriggerBit);
  pinlog('T', level ? 1 : 0, 0, now_ticks());
  g_line_high = level;
}
}  // namespace

// The trigger's edge at its tick (the step interrupt alone is more urgent), then the pulse's other edge onto the
// timer when it was handed over with it.
extern "C" void DUALTIMER_IRQHandler() {
  reg(kDualTimer + kDtIntClr) = 1u;
  if (!g_edge_armed) return;  // the free-running counter's wrap (171 s)
  const uint64_t at = g_edge_tick;
  while (now_ticks() < at) {
  }
  trigger_line(g_edge_level);
  if (g_then_armed) {
    g_edge_tick = g_then_tick;
    g_edge_level = !g_edge_level;
    g_then_armed = false;
    trigger_arm(g_edge_tick);
  } else {
    g_edge_armed = false;
  }
}

void M4Hal::init() {
  reg(kGpio0 + kGpioDataOut) = g_gpio_out;
  stepper_init();
  reg(kDualTimer + kDtCtrl) = 0;
  reg(kDualTimer + kDtLoad) = 0xFFFFFFFFu;
  reg(kDualTimer + kDtIntClr) = 1u;
  reg(kDualTimer + kDtCtrl) = kDtEnable | kDtIntEnable | kDt32Bit;  // free-running
  nvic_enable(kDualTimerIrq, kTriggerPriority);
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

// An edge handed to the dual timer was switched at its tick by the interrupt above (more urgent than the loop that
// calls this when the edge is due); one that could not be handed over is set now (late).
void M4Hal::trigger_output(bool level, uint64_t at_us) {
  if (edge_handed(at_us)) return;
  const uint32_t m = basepri_raise(kTriggerPriority);
  trigger_line(level);
  basepri_restore(m);
}

void M4Hal::trigger_next(bool level, uint64_t at_us, uint64_t then_us) {
  if (edge_handed(at_us)) return;
  const uint64_t at = at_us * kTicksPerUs;
  if (at < now_ticks() + 2 * kTriggerAimTicks) return;  // too close: set when due
  const bool chain = then_us != ~uint64_t(0) && then_us > at_us;
  const uint32_t m = basepri_raise(kTriggerPriority);
  g_edge_tick = at;
  g_edge_level = level;
  g_then_tick = chain ? then_us * kTicksPerUs : 0;
  g_then_armed = chain;
  g_edge_armed = true;
  trigger_arm(at);
  basepri_restore(m);
  edge_us_ = at_us;
  then_us_ = chain ? then_us : ~uint64_t(0);
}

void M4Hal::trigger_idle() {
  if (edge_us_ == ~uint64_t(0) && !g_line_high) return;
  const uint32_t m = basepri_raise(kTriggerPriority);
  g_edge_armed = g_then_armed = false;
  if (g_line_high) trigger_line(false);
  basepri_restore(m);
  edge_us_ = then_us_ = ~uint64_t(0);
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
