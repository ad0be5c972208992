// Reset and interrupt vectors of the Cortex-M4 image (mps2-an386: 32 external interrupts): .data copied from
// flash, .bss zeroed, the FPU enabled, static constructors run, then main().
#include <stdint.h>

#include "board.h"

extern "C" {
extern uint32_t _sidata, _sdata, _edata, _sbss, _ebss, _estack;
extern void (*__init_array_start[])();
extern void (*__init_array_end[])();
int main();
void TIMER0_IRQHandler();
void TIMER1_IRQHandler();
void UART0RX_IRQHandler();
void DUALTIMER_IRQHandler();
void SysTick_Handler();

void Default_Handler() {
  for (;;) {
  }
}
void Reset_Handler() {
  for (uint32_t *s = &_sidata, *d = &_sdata; d < &_edata;) *d++ = *s++;
  for (uint32_t* d = &_sbss; d < &_ebss;) *d++ = 0;
  board::reg(board::kScbCpacr) |= 0xFu << 20;  // CP10, CP11: full access to the FPU
  __asm volatile("dsb\n isb" ::: "memory");
  for (auto* f = __init_array_start; f < __init_array_end; ++f) (*f)();
  main();
  Default_Handler();
}

using Vector = void (*)();
extern const Vector g_vectors[16 + 32];  // external linkage: the table is found by name (tests, debuggers)
__attribute__((section(".isr_vector"), used)) const Vector g_vectors[16 + 32] = {
    reinterpret_cast<Vector>(&_estack),
    Reset_Handler,
    Default_Handler,  // NMI
    Default_Handler,  // HardFault
    Default_Handler,  // MemManage
    Default_Handler,  // BusFault
    Default_Handler,  // UsageFault
    nullptr, nullptr, nullptr, nullptr,
    Default_Handler,  // SVCall
    Default_Handler,  // DebugMonitor
    nullptr,
    Default_Handler,  // PendSV
    SysTick_Handler,  // SysTick: the LED clock (main.cpp)
    // External interrupts (AN386): 0 UART0 RX, 1 UART0 TX, ..., 8 Timer0, 9 Timer1, 10 dual timer
    UART0RX_IRQHandler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, TIMER0_IRQHandler, TIMER1_IRQHandler, DUALTIMER_IRQHandler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler, Default_Handler,
    Default_Handler, Default_Handler,
};
}
