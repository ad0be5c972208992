#include "uart.h"

#include <avr/interrupt.h>
#include <avr/io.h>
#include <util/atomic.h>

#include "board.h"

// The rings have plain C names: the interrupt handlers below are written in assembly.
extern "C" {
uint8_t rig_uart_rx[board::kRxSize];
volatile uint8_t rig_uart_rx_head = 0, rig_uart_rx_tail = 0;  // 256 entries: uint8_t indices wrap by themselves
uint8_t rig_uart_tx[board::kTxSize];
volatile uint8_t rig_uart_tx_head = 0, rig_uart_tx_tail = 0;  // 256 entries too
volatile uint16_t rig_uart_overruns = 0;
}

namespace board {
namespace {
static_assert(kRxSize == 256 && kTxSize == 256, "ring indices are uint8_t");
uint8_t* const g_rx = rig_uart_rx;
uint8_t* const g_tx = rig_uart_tx;
volatile uint8_t& g_rx_head = rig_uart_rx_head;
volatile uint8_t& g_rx_tail = rig_uart_rx_tail;
volatile uint8_t& g_tx_head = rig_uart_tx_head;
volatile uint8_t& g_tx_tail = rig_uart_tx_tail;
volatile uint16_t& g_overruns = rig_uart_overruns;
}  // namespace

void uart_init() {
  // U2X0 before the divisor: the baud rate follows both on the chip, but simavr computes it when UBRR0 is
  // written (written first, it modelled 58 823 baud: every frame took twice its time on the simulated wire).
  UCSR0A = _BV(U2X0);
  UBRR0 = kUbrr;
  UCSR0C = _BV(UCSZ01) | _BV(UCSZ00);             // 8N1
  UCSR0B = _BV(RXEN0) | _BV(TXEN0) | _BV(RXCIE0);  // UDRIE0 only while there is data to send
}

// The step interrupt (Timer4, stepper.cpp) comes after both UART interrupts in the chip's fixed order, so each of
// them holds a due step back for as long as it keeps interrupts off: in C (70 and 83 cycles, register saves
// included) one after the other they made a step 8.9 µs late at the 50 kHz peaks.  In assembly, saving only what
// they use:
//   RX: status and byte read, its own interrupt masked (a second byte in the UART's FIFO waits for the next one:
//       bytes stay in order), then interrupts on for the store; ~27 cycles off at the start, ~22 at the end.
//   UDRE: one byte out of the ring into UDR0 (or, the ring empty, UDRIE0 off): ~50 cycles, interrupts off (UDRE
//       stays set until UDR0 is written, so it cannot let the others in before that; it is short anyway).
// A byte with a framing error or a hardware overrun, or one that finds the ring full (then dropped: the frame fails
// its CRC), counts in rig_uart_overruns.
ISR(USART0_RX_vect, ISR_NAKED) {
  asm volatile(
      "push r24                        \n\t"
      "in r24, __SREG__                \n\t"
      "push r24                        \n\t"
      "push r25                        \n\t"
      "push r30                        \n\t"
      "lds r25, %[ucsra]               \n\t"  // status first: its error bits are the byte's in UDR0
      "lds r24, %[udr]                 \n\t"
      "lds r30, %[ucsrb]               \n\t"
      "andi r30, %[norxcie]            \n\t"
      "sts %[ucsrb], r30               \n\t"
      "sei                             \n\t"
      "push r31                        \n\t"
      "andi r25, %[errs]               \n\t"
      "breq 1f                         \n\t"
      "lds r30, rig_uart_overruns      \n\t"
      "lds r31, rig_uart_overruns+1    \n\t"
      "adiw r30, 1                     \n\t"
      "sts rig_uart_overruns+1, r31    \n\t"
      "sts rig_uart_overruns, r30      \n\t"
      "1: lds r30, rig_uart_rx_head    \n\t"
      "mov r25, r30                    \n\t"
      "inc r25                         \n\t"
      "lds r31, rig_uart_rx_tail       \n\t"
      "cp r25, r31                     \n\t"
      "brne 2f                         \n\t"
      "lds r30, rig_uart_overruns      \n\t"  // ring full
      "lds r31, rig_uart_overruns+1    \n\t"
      "adiw r30, 1                     \n\t"
      "sts rig_uart_overruns+1, r31    \n\t"
      "sts rig_uart_overruns, r30      \n\t"
      "rjmp 3f                         \n\t"
      "2: ldi r31, 0                   \n\t"
      "subi r30, lo8(-(rig_uart_rx))   \n\t"
      "sbci r31, hi8(-(rig_uart_rx))   \n\t"
      "st Z, r24                       \n\t"
      "sts rig_uart_rx_head, r25       \n\t"
      "3: pop r31                      \n\t"
      "cli                             \n\t"
      "lds r30, %[ucsrb]               \n\t"
      "ori r30, %[rxcie]               \n\t"
      "sts %[ucsrb], r30               \n\t"
      "pop r30                         \n\t"
      "pop r25                         \n\t"
      "pop r24                         \n\t"
      "out __SREG__, r24               \n\t"
      "pop r24                         \n\t"
      "reti                            \n\t" ::[ucsra] "i"(_SFR_MEM_ADDR(UCSR0A)),
      [udr] "i"(_SFR_MEM_ADDR(UDR0)), [ucsrb] "i"(_SFR_MEM_ADDR(UCSR0B)), [norxcie] "i"(uint8_t(~_BV(RXCIE0))),
      [rxcie] "i"(_BV(RXCIE0)), [errs] "i"(_BV(DOR0) | _BV(FE0)));
}

ISR(USART0_UDRE_vect, ISR_NAKED) {
  asm volatile(
      "push r24                        \n\t"
      "in r24, __SREG__                \n\t"
      "push r24                        \n\t"
      "push r30                        \n\t"
      "push r31                        \n\t"
      "lds r30, rig_uart_tx_tail       \n\t"
      "lds r24, rig_uart_tx_head       \n\t"
      "cp r30, r24                     \n\t"
      "breq 1f                         \n\t"
      "mov r24, r30                    \n\t"
      "inc r24                         \n\t"
      "sts rig_uart_tx_tail, r24       \n\t"  // (interrupts off: nobody sees it before UDR0 below)
      "ldi r31, 0                      \n\t"
      "subi r30, lo8(-(rig_uart_tx))   \n\t"
      "sbci r31, hi8(-(rig_uart_tx))   \n\t"
      "ld r24, Z                       \n\t"
      "sts %[udr], r24                 \n\t"
      "rjmp 2f                         \n\t"
      "1: lds r24, %[ucsrb]            \n\t"  // nothing left: UDRIE0 off until uart_write has more
      "andi r24, %[noudrie]            \n\t"
      "sts %[ucsrb], r24               \n\t"
      "2: pop r31                      \n\t"
      "pop r30                         \n\t"
      "pop r24                         \n\t"
      "out __SREG__, r24               \n\t"
      "pop r24                         \n\t"
      "reti                            \n\t" ::[udr] "i"(_SFR_MEM_ADDR(UDR0)),
      [ucsrb] "i"(_SFR_MEM_ADDR(UCSR0B)), [noudrie] "i"(uint8_t(~_BV(UDRIE0))));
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
