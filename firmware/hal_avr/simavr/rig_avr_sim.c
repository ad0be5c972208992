/* Runs the Mega 2560 rig-controller image under simavr, in simulated time, from a line script.
 *   rig_avr_sim FIRMWARE.elf [BSS_END_HEX]     script on stdin, results on stdout
 * Script lines:
 *   send HEX          queue bytes for UART0 (sent at 115200 baud pacing, 10 bits a byte)
 *   run US            advance simulated time by US microseconds
 *   pin P B LEVEL     drive input pin P<B> (e.g. "pin E 4 1": e-stop contact open)
 *   adc CH MV         ADC channel CH input in millivolts
 *   leds              print "leds T_US MASK" (PORTL << 8 | PORTC)
 *   stack             print "stack_free BYTES" (untouched stack paint above .bss, needs BSS_END)
 *   peek ADDR N       print "peek CYCLE HEX": N bytes of data space from ADDR (hex, as avr-nm gives it)
 *   trace N           run N instructions, printing "pc CYCLE PC SREG TIFR1" before each (avr-addr2line -e)
 *   watch_leds        from now on print "led CYCLE MASK" after every write to PORTC or PORTL (the LED clock)
 * Output lines (times in CPU cycles at 16 MHz):
 *   frame CYCLE HEX   one wire frame from UART0 (up to and including its 0x00 delimiter)
 *   step CYCLE DIR    rising edge on STEP (PA0) with the DIR (PA1) level
 *   enable CYCLE L    ENABLE (PA2) level change (0 = driver enabled)
 *   trig CYCLE L      camera trigger (PB6 / OC1B) level change
 *   led CYCLE MASK    after a PORTC / PORTL write, once watch_leds is given (PORTL << 8 | PORTC)
 *   done CYCLE        after each run
 * The CPU's sleep is skipped (no wall-clock waiting): the run is as fast as the host allows. */
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "avr_adc.h"
#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"

#define F_CPU 16000000u
#define CYCLES_PER_BYTE (10u * F_CPU / 115200u)

static avr_t* avr;
static uint8_t in_q[1 << 16];
static size_t in_head, in_tail;
static avr_cycle_count_t next_in;
static int xoff;
static uint8_t out_buf[4096];
static size_t out_n;
static avr_cycle_count_t out_first;

static void no_sleep(avr_t* a, avr_cycle_count_t how_long) { (void)a; (void)how_long; }

static void on_uart_out(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq; (void)param;
  if (out_n == 0) out_first = avr->cycle;
  if (out_n < sizeof(out_buf)) out_buf[out_n++] = (uint8_t)value;
  if (value == 0) {
    printf("frame %llu ", (unsigned long long)avr->cycle);
    for (size_t i = 0; i < out_n; ++i) printf("%02x", out_buf[i]);
    printf("\n");
    out_n = 0;
  }
}
static void on_xon(struct avr_irq_t* irq, uint32_t value, void* param) { (void)irq; (void)value; (void)param; xoff = 0; }
static void on_xoff(struct avr_irq_t* irq, uint32_t value, void* param) { (void)irq; (void)value; (void)param; xoff = 1; }

static int dir_level = 0;
static void on_pin(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  const char* name = (const char*)param;
  if (!strcmp(name, "step")) {
    if (value) printf("step %llu %d\n", (unsigned long long)avr->cycle, dir_level);
  } else if (!strcmp(name, "dir")) {
    dir_level = value ? 1 : 0;
  } else {
    printf("%s %llu %u\n", name, (unsigned long long)avr->cycle, value ? 1u : 0u);
  }
}

/* Levels the script drives on input pins.  simavr echoes a PORT write (the firmware switching on
 * its pull-ups) onto the pins, so the driven levels are re-applied after every PORTx write. */
static int driven[12][8];
static int reapply;
static void on_port_write(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq; (void)value; (void)param;
  reapply = 1;
}
static void drive(char port, int bit, int level) {
  driven[port - 'A'][bit] = level ? 1 : 2;
  avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), level ? 1 : 0);
}
static void reapply_driven(void) {
  reapply = 0;
  for (int p = 0; p < 12; ++p)
    for (int b = 0; b < 8; ++b)
      if (driven[p][b]) avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('A' + p), b), driven[p][b] == 1);
}

static int leds_on;
static unsigned led_c, led_l;  /* the value each PORT write carries (the data space may lag the notification) */
static void on_led_write(struct avr_irq_t* irq, uint32_t value, void* param) {
  (void)irq;
  if (*(const char*)param == 'C') led_c = value & 0xFFu;
  else led_l = value & 0xFFu;
  if (leds_on) printf("led %llu %u\n", (unsigned long long)avr->cycle, led_c | (led_l << 8));
}

static void watch(char port, int bit, const char* name) {
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ(port), bit), on_pin, (void*)name);
}

static void feed_uart(void) {  /* the next queued byte, at the wire's pace */
  if (in_head != in_tail && !xoff && avr->cycle >= next_in) {
    avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT), in_q[in_tail]);
    in_tail = (in_tail + 1) & (sizeof(in_q) - 1);
    next_in = avr->cycle + CYCLES_PER_BYTE;
  }
}

static void run_until(avr_cycle_count_t target) {
  while (avr->cycle < target) {
    feed_uart();
    const int state = avr_run(avr);
    if (reapply) reapply_driven();
    if (state == cpu_Done || state == cpu_Crashed) {
      printf("error cpu stopped (state %d) at cycle %llu\n", state, (unsigned long long)avr->cycle);
      fflush(stdout);
      exit(3);
    }
  }
}

int main(int argc, char** argv) {
  if (argc < 2) {
    fprintf(stderr, "usage: rig_avr_sim FIRMWARE.elf [BSS_END_HEX] < script\n");
    return 2;
  }
  elf_firmware_t fw;
  memset(&fw, 0, sizeof(fw));
  if (elf_read_firmware(argv[1], &fw) != 0) {
    fprintf(stderr, "rig_avr_sim: cannot read %s\n", argv[1]);
    return 2;
  }
  const unsigned long bss_end = argc > 2 ? strtoul(argv[2], NULL, 16) : 0;
  avr = avr_make_mcu_by_name("atmega2560");
  if (!avr) {
    fprintf(stderr, "rig_avr_sim: simavr has no atmega2560 core\n");
    return 2;
  }
  avr_init(avr);
  avr->frequency = F_CPU;
  avr->vcc = avr->avcc = avr->aref = 5000;
  avr->sleep = no_sleep;
  avr_load_firmware(avr, &fw);
  avr->frequency = F_CPU;
  avr->log = 0;

  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~AVR_UART_FLAG_STDIO;  /* keep the firmware's bytes off our stdout */
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), on_uart_out, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XON), on_xon, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUT_XOFF), on_xoff, NULL);
  watch('A', 1, "dir");
  watch('A', 0, "step");
  watch('A', 2, "enable");
  watch('B', 6, "trig");
  /* Board wiring at rest: e-stop NC contact closed (PE4 low), limit switch open (PE5 high). */
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('E'), IOPORT_IRQ_REG_PORT), on_port_write, NULL);
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('C'), IOPORT_IRQ_REG_PORT), on_led_write, (void*)"C");
  avr_irq_register_notify(avr_io_getirq(avr, AVR_IOCTL_IOPORT_GETIRQ('L'), IOPORT_IRQ_REG_PORT), on_led_write, (void*)"L");
  drive('E', 4, 0);
  drive('E', 5, 1);

  char line[1 << 17];
  while (fgets(line, sizeof(line), stdin)) {
    char cmd[16] = {0};
    if (sscanf(line, "%15s", cmd) != 1) continue;
    if (!strcmp(cmd, "send")) {
      const char* h = line + 4;
      while (*h == ' ') ++h;
      for (; h[0] && h[1] && h[0] != '\n'; h += 2) {
        unsigned v;
        if (sscanf(h, "%2x", &v) != 1) break;
        in_q[in_head] = (uint8_t)v;
        in_head = (in_head + 1) & (sizeof(in_q) - 1);
      }
      if (next_in < avr->cycle) next_in = avr->cycle;
    } else if (!strcmp(cmd, "run")) {
      unsigned long long us = 0;
      sscanf(line + 3, "%llu", &us);
      run_until(avr->cycle + us * (F_CPU / 1000000u));
      printf("done %llu\n", (unsigned long long)avr->cycle);
    } else if (!strcmp(cmd, "pin")) {
      char port = 0;
      int bit = 0, level = 0;
      if (sscanf(line + 3, " %c %d %d", &port, &bit, &level) == 3 && port >= 'A' && port <= 'L' && bit >= 0 && bit < 8)
        drive(port, bit, level);
    } else if (!strcmp(cmd, "adc")) {
      int ch = 0, mv = 0;
      if (sscanf(line + 3, "%d %d", &ch, &mv) == 2)
        avr_raise_irq(avr_io_getirq(avr, AVR_IOCTL_ADC_GETIRQ, ADC_IRQ_ADC0 + ch), (uint32_t)mv);
    } else if (!strcmp(cmd, "leds")) {
      const unsigned mask = avr->data[0x28] | (avr->data[0x10B] << 8);  /* PORTC, PORTL */
      printf("leds %llu %u\n", (unsigned long long)(avr->cycle / (F_CPU / 1000000u)), mask);
    } else if (!strcmp(cmd, "watch_leds")) {
      leds_on = 1;
    } else if (!strcmp(cmd, "stack")) {
      unsigned long a = bss_end & 0xFFFF;
      const unsigned long top = avr->ramend;
      while (a <= top && avr->data[a] == 0xC5) ++a;
      printf("stack_free %lu\n", bss_end ? a - (bss_end & 0xFFFF) : 0);
    } else if (!strcmp(cmd, "trace")) {  /* trace N: run N instructions, printing "pc CYCLE PC SREG TIFR1" */
      unsigned long n = 0;
      sscanf(line + 5, "%lu", &n);
      for (unsigned long i = 0; i < n; ++i) {
        printf("pc %llu %x %02x %02x\n", (unsigned long long)avr->cycle, avr->pc, avr->data[0x5F], avr->data[0x36]);
        feed_uart();
        avr_run(avr);
      }
    } else if (!strcmp(cmd, "peek")) {  /* peek ADDR_HEX N: print "peek CYCLE HEX" of N data-space bytes */
      unsigned long addr = 0, n = 0;
      if (sscanf(line + 4, "%lx %lu", &addr, &n) == 2) {
        printf("peek %llu ", (unsigned long long)avr->cycle);
        for (unsigned long i = 0; i < n && (addr & 0xFFFF) + i <= avr->ramend; ++i)
          printf("%02x", avr->data[(addr & 0xFFFF) + i]);
        printf("\n");
      }
    } else if (!strcmp(cmd, "quit")) {
      break;
    }
    fflush(stdout);
  }
  return 0;
}
