#include "clock.h"

#include "board.h"

namespace board {
namespace {
constexpr uint32_t kPeriodUs = 1u << 27;
constexpr uint32_t kReload = kTicksPerUs * kPeriodUs - 1u;  // 3 355 443 199: one period = 2^27 µs (134 s)
volatile uint32_t g_wraps = 0;

// (wraps, ticks elapsed in the current period), consistent with each other.
inline void read_clock(uint32_t& wraps, uint32_t& elapsed) {
  const uint32_t m = irq_save();
  const uint32_t v = reg(kTimer0 + kTimerValue);
  uint32_t w = g_wraps;
  // Wrapped, interrupt not yet taken (within 42 ms of the reload: the flag is read only then, one register
  // read less on every other visit).
  if (v > kReload - (1u << 20) && (reg(kTimer0 + kTimerIntStatus) & 1u)) ++w;
  irq_restore(m);
  wraps = w;
  elapsed = kReload - v;
}
}  // namespace

// Masked: the step interrupt (higher priority) reads the clock, which must not see the flag cleared and the
// count not yet raised.
extern "C" void TIMER0_IRQHandler() {
  const uint32_t m = irq_save();
  reg(kTimer0 + kTimerIntStatus) = 1u;  // INTCLEAR
  g_wraps = g_wraps + 1;
  irq_restore(m);
}

void nvic_enable(int irq, uint8_t priority) {
  reinterpret_cast<volatile uint8_t*>(kNvicIpr)[irq] = priority;
  reg(kNvicIser + 4u * uint32_t(irq / 32)) = 1u << (irq % 32);
}

void clock_init() {
  reg(kTimer0 + kTimerCtrl) = 0;
  reg(kTimer0 + kTimerReload) = kReload;
  reg(kTimer0 + kTimerValue) = kReload;
  reg(kTimer0 + kTimerIntStatus) = 1u;
  // SysTick counts the same 25 MHz from (one instruction after) the same instant: its first interrupt comes
  // 25 000 ticks after it starts, then every 25 000, i.e. at the start of every millisecond of board time.
  reg(kSystCsr) = 0;
  reg(kSystRvr) = kTicksPerUs * 1000u - 1u;
  reg(kSystCvr) = 0;
  reg(kScbShpr3) = (reg(kScbShpr3) & 0x00FFFFFFu) | (uint32_t(kLedPriority) << 24);
  const uint32_t systick_on = kSystEnable | kSystTickInt | kSystClkSource;
  reg(kTimer0 + kTimerCtrl) = kTimerEnable | kTimerIrqEnable;
  reg(kSystCsr) = systick_on;
  nvic_enable(kTimer0Irq, 0x40);
}

void hold_led_timer(bool hold) {
  if (hold) basepri_raise(kLedPriority);
  else basepri_restore(0);  // the main loop runs with BASEPRI 0
}

uint64_t now_ticks() {
  uint32_t w, e;
  read_clock(w, e);
  return uint64_t(w) * (uint64_t(kReload) + 1u) + e;
}

uint64_t now_us() {
  uint32_t w, e;
  read_clock(w, e);
  return (uint64_t(w) << 27) + e / kTicksPerUs;
}

void wait_until_tick(uint64_t t) {
  while (now_ticks() < t) {
  }
}

}  // namespace board
