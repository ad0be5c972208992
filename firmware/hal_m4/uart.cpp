#include "uart.h"

#include "board.h"
#include "clock.h"

namespace board {
namespace {
constexpr uint32_t kRxSize = 512;  // two full APPEND frames
uint8_t g_rx[kRxSize];
volatile uint32_t g_rx_head = 0, g_rx_tail = 0, g_overruns = 0;

void put(uint32_t base, uint8_t b) {
  while (reg(base + kUartState) & kUartTxFull) {
  }
  reg(base + kUartData) = b;
}
}  // namespace

// The flag is cleared before the data register is drained: a byte that arrives after the last look raises it
// again.  (Cleared after, such a byte was never taken: QEMU holds the next byte while RXFULL is set, so the
// link stalled for good — seen as a command left unanswered under load.)
extern "C" void UART0RX_IRQHandler() {
  reg(kUart0 + kUartIntStatus) = kUartRxInt;  // INTCLEAR
  while (reg(kUart0 + kUartState) & kUartRxFull) {
    const uint8_t b = uint8_t(reg(kUart0 + kUartData));
    const uint32_t next = (g_rx_head + 1u) % kRxSize;
    if (next == g_rx_tail) g_overruns = g_overruns + 1;  // ring full: the frame fails its CRC
    else {
      g_rx[g_rx_head] = b;
      g_rx_head = next;
    }
  }
}

void uart_init() {
  reg(kUart0 + kUartBaudDiv) = kSysClkHz / kBaud;
  reg(kUart0 + kUartCtrl) = kUartTxEn | kUartRxEn | kUartRxIntEn;
  for (uint32_t base = kUart1; base <= kUart2; base += kUart2 - kUart1) {
    reg(base + kUartBaudDiv) = kSysClkHz / kBaud;
    reg(base + kUartCtrl) = kUartTxEn;
  }
  nvic_enable(kUart0RxIrq, 0x80);
}

bool uart_rx_ready() { return g_rx_head != g_rx_tail; }

bool uart_read(uint8_t& b) {
  const uint32_t t = g_rx_tail;
  if (t == g_rx_head) return false;
  b = g_rx[t];
  g_rx_tail = (t + 1u) % kRxSize;
  return true;
}

void uart_write(const uint8_t* d, size_t n) {
  for (size_t i = 0; i < n; ++i) put(kUart0, d[i]);
}

uint32_t uart_rx_overruns() { return g_overruns; }

namespace {
void record(uint32_t uart, uint8_t kind, uint8_t level, uint16_t value, uint64_t tick) {
  const uint32_t t = uint32_t(tick);
  const uint8_t rec[8] = {kind, level, uint8_t(value), uint8_t(value >> 8),
                          uint8_t(t), uint8_t(t >> 8), uint8_t(t >> 16), uint8_t(t >> 24)};
  const uint32_t m = basepri_raise(kLedPriority);  // whole: the LED clock's and trigger's interrupts log here too
  for (uint8_t b : rec) put(uart, b);
  basepri_restore(m);
}
}  // namespace

void steplog(uint8_t dir, uint64_t tick) {
  const uint32_t w = (uint32_t(tick) & 0x7FFFFFFFu) | (dir ? 0x80000000u : 0u);
  volatile uint32_t& data = reg(kUart1 + kUartData);
  data = uint8_t(w);
  data = uint8_t(w >> 8);
  data = uint8_t(w >> 16);
  data = uint8_t(w >> 24);
}
void pinlog(uint8_t kind, uint8_t level, uint16_t value, uint64_t tick) { record(kUart2, kind, level, value, tick); }

}  // namespace board
