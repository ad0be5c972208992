#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board.h"

namespace board {
namespace {
uint8_t g_rx[kRxSize];
volatile uint8_t g_rx_head = 0, g_rx_tail = 0;  // 256 entries: uint8_t indices wrap by themselves
uint8_t g_tx[kTxSize];
volatile uint8_t g_tx_head = 0, g_tx_tail = 0;  // 256 entries too (byte indices: the UDRE interrupt is short)
volatile uint16_t g_overruns = 0;
static_assert(kRxSize == 256 && kTxSize == 256, "ring indices are uint8_t");
}  // namespace

void uart_init() {
  // U2X0 before the divisor: the baud rate follows both on the chip, but simavr computes it when UBRR0 is
  // written (written first, it modelled 58 823 baud: every frame took twice its time on the simulated wire).
  UCSR0A = _BV(U2X0);
  UBRR0 = kUbrr;
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);             // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);  // UDRIE0 only while there is data to send
}

ISR(USART0_RX_vect) {
  const uint8_t status = UCSR0A;
  const uint8_t b = UDR0;
  if (status & (_BV(DOR0) | _BV(FE0))) g_overruns = g_overruns + 1;
  const uint8_t next = uint8_t(g_rx_head + 1);
  if (next == g_rx_tail) { g_overruns = g_overruns + 1; return; }  // ring full: the frame fails CRC
  g_rx[g_rx_head] = b;
  g_rx_head = next;
}

ISR(USART0_UDRE_vect) {
  if (g_tx_head == g_tx_tail) { UCSR0B &= uint8_t(~_BV(UDRIE0)); return; }
  const uint8_t t = g_tx_tail;
  UDR0 = g_tx[t];
  g_tx_tail = uint8_t(t + 1);
}

bool uart_rx_ready() { return g_rx_head != g_rx_tail; }

bool uart_read(uint8_t& b) {
  if (g_rx_head == g_rx_tail) return false;
  b = g_rx[g_rx_tail];
  g_rx_tail = uint8_t(g_rx_tail + 1);
  return true;
}

uint16_t uart_rx_overruns() {
  uint16_t v;
  ATOMIC_BLOCK(ATOMIC_RESTORESTATE) { v = g_overruns; }
  return v;
}

void uart_write(const uint8_t* d, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    const uint8_t next = uint8_t(g_tx_head + 1);
    while (next == g_tx_tail) {  // ring full
      if (SREG & _BV(SREG_I)) continue;  // the UDRE interrupt makes room
      if (UCSR0A & _BV(UDRE0)) {  // interrupts off: move one byte out by hand
        UDR0 = g_tx[g_tx_tail];
        g_tx_tail = uint8_t(g_tx_tail + 1);
      }
    }
    g_tx[g_tx_head] = d[i];
    ATOMIC_BLOCK(ATOMIC_RESTORESTATE) {
      g_tx_head = next;
      UCSR0B |= _BV(UDRIE0);
    }
  }
}

}  // namespace board
