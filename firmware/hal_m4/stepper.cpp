#include "stepper.h"

#include "board.h"
#include "clock.h"
#include "gpio.h"
#include "uart.h"

namespace board {
namespace {
using rig::StepRing;
enum Phase : uint8_t { kIdle, kStepNext, kPulseEnd };

StepRing g_ring;
volatile uint8_t g_phase = kIdle;
uint64_t g_half = 0;       // absolute time of the entry being played or armed, 0.5 µs units
uint64_t g_due_tick = 0;   // its 25 MHz tick

// Ticks from Timer1 reaching 0 to the step's clock reading in the interrupt (interrupt entry, the flag, the
// pin write, the clock read) plus the load's own instructions: measured under QEMU (-icount shift=5, 32 ns an
// instruction) as a constant 32 ticks (1.28 µs), so the load aims that much earlier.  A board measures its own.
constexpr uint32_t kEntryTicks = 32;
constexpr uint32_t kHighTicks = kStepHighUs * kTicksPerUs;

inline uint16_t half_of(uint16_t e) { return uint16_t(e & 0xFFFEu); }
inline uint64_t tick_of_half(uint64_t half) { return (half >> 1) * kTicksPerUs; }

// Timer1 interrupts at board tick `at` (at once when that has passed).
inline void arm_at(uint64_t at) {
  const uint64_t now = now_ticks();
  const uint64_t aim = at > kEntryTicks ? at - kEntryTicks : 0;
  reg(kTimer1 + kTimerValue) = aim > now + 1 ? uint32_t(aim - now) : 1u;
}

inline void set_dir(uint16_t e) {
  if (e & 1u) gpio_write_isr(kDirBit, 0);
  else gpio_write_isr(0, kDirBit);
}
}  // namespace

StepRing& step_ring() { return g_ring; }
bool stepper_running() { return g_phase != kIdle; }

void stepper_init() {
  reg(kTimer1 + kTimerCtrl) = 0;
  reg(kTimer1 + kTimerReload) = 0xFFFFFFFFu;  // after an interrupt the counter restarts from here: 171 s
  reg(kTimer1 + kTimerIntStatus) = 1u;
  reg(kTimer1 + kTimerCtrl) = kTimerEnable | kTimerIrqEnable;
  nvic_enable(kTimer1Irq, 0x00);  // above the clock's wrap (0x40) and the UART (0x80)
}

void stepper_start() {
  const uint32_t m = irq_save();
  if (!g_ring.running && g_ring.tail != g_ring.head) {
    const uint16_t e = g_ring.tick[g_ring.tail];
    const uint64_t now_half = now_us() << 1;
    g_half = now_half + int64_t(int16_t(uint16_t(half_of(e) - uint16_t(now_half))));
    g_due_tick = tick_of_half(g_half);
    set_dir(e);
    g_ring.running = true;
    g_phase = kStepNext;
    arm_at(g_due_tick);
  }
  irq_restore(m);
}

void stepper_halt() {
  const uint32_t m = irq_save();
  g_phase = kIdle;
  g_ring.running = false;
  gpio_write_isr(0, kStepBit);
  reg(kTimer1 + kTimerIntStatus) = 1u;
  irq_restore(m);
}

extern "C" void TIMER1_IRQHandler() {
  reg(kTimer1 + kTimerIntStatus) = 1u;  // INTCLEAR
  const uint8_t phase = g_phase;
  if (phase == kStepNext) {
    gpio_write_isr(kStepBit, 0);
    const uint64_t t = now_ticks();
    g_ring.tail = uint8_t((g_ring.tail + 1) & StepRing::kMask);  // played: no longer pending
    steplog(uint8_t((gpio_out() & kDirBit) ? 1 : 0), t);
    g_phase = kPulseEnd;
    reg(kTimer1 + kTimerValue) = kHighTicks;  // the pulse ends kStepHighUs (and a few instructions) from t
    return;
  }
  if (phase != kPulseEnd) return;  // idle: the counter's 171 s wrap
  gpio_write_isr(0, kStepBit);
  const uint8_t tail = g_ring.tail;
  if (tail == g_ring.head) {
    g_phase = kIdle;
    g_ring.running = false;
    return;
  }
  const uint16_t e = g_ring.tick[tail];
  g_half += uint16_t(half_of(e) - uint16_t(g_half));  // entries in order, less than 32.8 ms apart
  g_due_tick = tick_of_half(g_half);
  set_dir(e);
  g_phase = kStepNext;
  arm_at(g_due_tick);
}

}  // namespace board
