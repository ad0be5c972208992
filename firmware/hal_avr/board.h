// Arduino Mega 2560 (ATmega2560, 16 MHz crystal, 8 KB SRAM, 256 KB flash) board parameters and pin
// map of the rig controller.  The wiring table is in firmware/README.md; keep the two in step.
#pragma once
#include <avr/io.h>

#ifndef F_CPU
#define F_CPU 16000000UL
#endif
#if F_CPU != 16000000UL
#error "the Mega 2560 port assumes the board's 16 MHz crystal (TIMER_CLK_HZ default, baud divisor)"
#endif

namespace board {

constexpr unsigned long kBaud = 115200;  // drivers/serial_link.py default
// UART0 divisor with U2X0 (double speed): 16 MHz / (8 * (16 + 1)) = 117 647 baud (+2.1 %, the
// divisor every Arduino core uses at 115200; the Mega's 16U2 bridge runs at the same rate).
constexpr uint16_t kUbrr = 16;
constexpr uint8_t kTimer1TicksPerUs = 2;  // Timer1 at F_CPU / 8: the board clock, 0.5 µs per tick

// Motor driver (step/dir drivers such as DM542, TB6600, DRV8825), Mega digital pins 22, 23, 24.  STEP is
// raised first thing in the Timer4 compare interrupt at each step's tick (stepper.h).
#define RIG_STEP_PORT PORTA
#define RIG_STEP_DDR DDRA
constexpr uint8_t kStepBit = PA0;    // D22, rising edge = one micro-step
constexpr uint8_t kDirBit = PA1;     // D23, high = positive direction
constexpr uint8_t kEnableBit = PA2;  // D24, LOW = driver enabled (ENA active low)
constexpr uint8_t kStepHighUs = 3;   // step pulse width (DM542 needs 2.5 µs, DRV8825 1.9 µs)
// The fastest schedule this port plays with every step within 10 µs of its planned time, measured under
// simavr (drivers/firmware_bench.py, `tankside firmware bench --board mega2560`): plain segments 58.8 kHz with
// heartbeats and an APPEND checked mid-run (worst 2.2 µs; 62.5 kHz falls behind; 55.6 kHz before the UART handlers
// went to assembly); ramp segments of the rig's fastest plan (6 Hz at 2.65 mm = 100 mm/s, 50 kHz peaks) streamed by
// the host's own flow control (the queue full at START, APPENDs as it frees, heartbeats, a 100 fps trigger, the LED
// clock on Timer5; tests/firmware/test_streamed_plans.py): worst 3.8 µs (6.3 µs before).
// The 256-entry step ring (src/step_ring.h: 5 ms at 50 kHz) rides out the main loop's longest visits (an
// APPEND checked, a HEARTBEAT answered), which drained the former 128 entries (2.5 ms) at 50 kHz.  The ceiling
// holds for every case: 50 kHz, the rig's 100 mm/s at 500 steps/mm (the first port managed 15 kHz, the
// 128-entry ring 37 kHz).  BOARD_MAX_STEP_RATE_HZ.
#ifdef RIG_BOARD_MAX_STEP_RATE_HZ
constexpr uint32_t kMaxStepRateHz = RIG_BOARD_MAX_STEP_RATE_HZ;  // the bench image (hal_avr/Makefile)
#else
constexpr uint32_t kMaxStepRateHz = 50000;
#endif

// Inputs on port E with pull-ups.  E-stop: normally-closed contact to GND on D2 (INT4); the input
// reads HIGH when the button is pressed or the wire is cut (fail-safe).  Limit switch: normally-open
// contact to GND on D3; LOW = on the switch.
#define RIG_IN_PORT PORTE
#define RIG_IN_PIN PINE
#define RIG_IN_DDR DDRE
constexpr uint8_t kEstopBit = PE4;  // D2 = INT4
constexpr uint8_t kLimitBit = PE5;  // D3

// Camera trigger: OC1B (PB6, D12), switched by Timer1 compare-match B hardware at the exact tick.
constexpr uint8_t kTriggerBit = PB6;

// LED binary clock: LED 0..7 on PORTC (D37..D30), LED 8..15 on PORTL (D49..D42), switched by Timer5's interrupt at
// every millisecond of board time (clock.cpp, main.cpp).
constexpr uint8_t kLedCount = 16;

// Wave probe: ADC0 (A0, PF0), AVcc reference, 10-bit counts.
constexpr uint8_t kProbeAdcChannel = 0;

}  // namespace board
