// Cortex-M4 port of the rig controller (the Arduino Nano 33 BLE class: nRF52840, Cortex-M4F at 64 MHz), built
// for and tested on QEMU's `mps2-an386` machine (ARM MPS2 board, AN386 FPGA image: a Cortex-M4 with CMSDK
// peripherals).  This file is the board's memory map and parameters; firmware/README.md ("Cortex-M4 port") has
// the long form.  The nRF52840's own peripherals (UARTE, USBD for native USB CDC, TIMER, GPIOTE) are not
// written: their vendor headers (nrfx, CMSIS) are in no registry this project can install from.
#pragma once
#include <stdint.h>

namespace board {

// Memory-mapped register at an address.
inline volatile uint32_t& reg(uint32_t addr) { return *reinterpret_cast<volatile uint32_t*>(addr); }

constexpr uint32_t kSysClkHz = 25000000;  // MPS2 SYSCLK: the CMSDK timers' and UARTs' clock

// CMSDK APB UART (QEMU hw/char/cmsdk-apb-uart.c): UART0 = the protocol link (the host's serial port),
// UART1 and UART2 = the pin logs (uart.h), what a logic analyser on the STEP/DIR/trigger/LED pins would record.
constexpr uint32_t kUart0 = 0x40004000, kUart1 = 0x40005000, kUart2 = 0x40006000;
constexpr uint32_t kUartData = 0x00, kUartState = 0x04, kUartCtrl = 0x08, kUartIntStatus = 0x0C, kUartBaudDiv = 0x10;
constexpr uint32_t kUartTxFull = 1u << 0, kUartRxFull = 1u << 1;                       // STATE
constexpr uint32_t kUartTxEn = 1u << 0, kUartRxEn = 1u << 1, kUartRxIntEn = 1u << 3;  // CTRL
constexpr uint32_t kUartRxInt = 1u << 1;                                              // INTSTATUS / INTCLEAR
constexpr uint32_t kBaud = 115200;                                                    // drivers/serial_link.py
constexpr int kUart0RxIrq = 0;

// CMSDK APB timers (down-counters at SYSCLK, interrupt when they reach 0 and reload).  Timer0 = the board clock
// (clock.h); Timer1 = the step/wake-up timer (stepper.h).
constexpr uint32_t kTimer0 = 0x40000000, kTimer1 = 0x40001000;
constexpr uint32_t kTimerCtrl = 0x00, kTimerValue = 0x04, kTimerReload = 0x08, kTimerIntStatus = 0x0C;
constexpr uint32_t kTimerEnable = 1u << 0, kTimerIrqEnable = 1u << 3;
constexpr int kTimer0Irq = 8, kTimer1Irq = 9;

// CMSDK AHB GPIO0 (not modelled by QEMU 7.2: writes are accepted and, with `-d unimp`, logged): the motor
// driver's STEP/DIR/ENABLE, the camera trigger and the inputs.  Bit numbers as on the Nano 33 BLE's header
// would be a board file of the nRF52840 port.
constexpr uint32_t kGpio0 = 0x40010000, kGpioData = 0x000, kGpioDataOut = 0x004;
constexpr uint32_t kStepBit = 1u << 0, kDirBit = 1u << 1, kEnableBit = 1u << 2, kTriggerBit = 1u << 3;
constexpr uint32_t kEstopBit = 1u << 4, kLimitBit = 1u << 5;  // inputs (read 0 under QEMU: released, off)
// MPS2 FPGA I/O block: LED register (the first LEDs of the binary clock are also logged in full, pinlog.h).
constexpr uint32_t kFpgaIoLed = 0x40028000;

constexpr uint32_t kNvicIser = 0xE000E100, kNvicIpr = 0xE000E400, kScbCpacr = 0xE000ED88;
// SysTick (the core's 24-bit down-counter, here at the processor clock = SYSCLK): the LED clock's millisecond
// interrupt (clock.h).  SHPR3 bits 31..24: its priority.
constexpr uint32_t kSystCsr = 0xE000E010, kSystRvr = 0xE000E014, kSystCvr = 0xE000E018, kScbShpr3 = 0xE000ED20;
constexpr uint32_t kSystEnable = 1u << 0, kSystTickInt = 1u << 1, kSystClkSource = 1u << 2;
// CMSDK APB dual timer (SP804 layout), its first counter: the camera trigger's edges (m4_hal.cpp).  Free-running
// 32-bit down-counter at SYSCLK; writing LOAD restarts it from that value; it interrupts on reaching 0.
constexpr uint32_t kDualTimer = 0x40002000;
constexpr uint32_t kDtLoad = 0x00, kDtCtrl = 0x08, kDtIntClr = 0x0C;
constexpr uint32_t kDtEnable = 1u << 7, kDtIntEnable = 1u << 5, kDt32Bit = 1u << 1;
constexpr int kDualTimerIrq = 10;
// Interrupt priorities (lower = more urgent): the step timer 0x00, the board clock's wrap 0x40, the LED clock 0x50
// (a few instructions), the camera trigger 0x60 (its handler waits up to 5 µs for the edge's tick: every edge of a
// 100 fps train has the same phase within the millisecond, so a train whose edges sit just after a millisecond's
// start would hold every such LED update back), UART0 RX 0x80.
constexpr uint8_t kLedPriority = 0x50, kTriggerPriority = 0x60;

constexpr uint32_t kStepHighUs = 3;  // step pulse width (DM542 needs 2.5 µs, DRV8825 1.9 µs)

// The fastest schedule this port plays with every step within 10 µs of its plan, measured under QEMU
// (drivers/firmware_bench.py, `tankside firmware bench --board cortex-m4`: 10-100 kHz back and forth with
// heartbeats and an APPEND checked mid-run, worst 0.68 µs; 125 kHz falls behind).  QEMU counts instructions
// (32 ns each) and is not cycle-accurate (firmware/README.md): a real nRF52840 needs its own figure.
// BOARD_MAX_STEP_RATE_HZ.
#ifdef RIG_BOARD_MAX_STEP_RATE_HZ
constexpr uint32_t kMaxStepRateHz = RIG_BOARD_MAX_STEP_RATE_HZ;  // the bench image (hal_m4/Makefile)
#else
constexpr uint32_t kMaxStepRateHz = 100000;
#endif

constexpr uint8_t kLedCount = 16;

}  // namespace board
