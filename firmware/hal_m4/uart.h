// UART0 (the protocol link) with an interrupt-filled receive ring, and the pin log on UART1.
#pragma once
#include <stddef.h>
#include <stdint.h>

namespace board {

void uart_init();
bool uart_rx_ready();
bool uart_read(uint8_t& b);  // next received byte, false if none
void uart_write(const uint8_t* d, size_t n);
uint32_t uart_rx_overruns();  // bytes lost because the ring was full

// Pin logs, what a logic analyser on the pins would show, stamped with the 25 MHz board clock read right
// after the pin write.  Steps of the step interrupt on UART1 (steplog): a u32 per step, bit 31 = DIR, bits
// 0..30 = the tick modulo 2^31; written without waiting for TXFULL (QEMU's UART takes a byte at once into its
// file backend, and a lost record would show as a missing step).  Everything else from the main loop on UART2
// (pinlog): 8 bytes, kind u8 ('S' homing step: level = DIR; 'E' ENABLE on; 'T' camera trigger; 'L' LEDs:
// value = mask), level u8, value u16, tick u32 (modulo 2^32).  This is an instrument of the QEMU build (a
// board would leave it out).
void steplog(uint8_t dir, uint64_t tick);
void pinlog(uint8_t kind, uint8_t level, uint16_t value, uint64_t tick);

}  // namespace board
