/*
 * telearm-profile: where the firmware spends the cycles of a line. Runs the real ELF in simavr without a
 * pty or throttling, feeds a line to USART0 at the wire rate, and counts, per program address, the cycles
 * executed while the busy pin (config.h kBusyPort/kBusyBit) is high: the same window bench/firmware.py
 * measures, interrupts that land in it included.
 *
 *   telearm-profile --elf build/telearm-fw.elf --line '<1,90.0,90>...' [--between '<1,150.0,0>...']
 *                   [--lines 20] [--baud 115200] [--busy-port B --busy-bit 5]
 *
 * Each of the --lines rounds sends --between (when given, not counted) then --line (counted), each after a
 * pause that walks the phase against the 20 ms servo frame, so the rounds see the frame rebuild at
 * different distances from the next frame as a stream of lines would. stdout, per round: "L <round> <busy
 * cycles>", then "A <round> <hex byte address> <cycles>" for every address that ran in the window.
 * bench/firmware_profile.py maps the addresses to functions.
 */
#define _GNU_SOURCE
#include <getopt.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"

#define FLASH_WORDS 16384u /* ATmega328P: 32 KiB */

static avr_uart_t *find_uart0(avr_t *avr) {
  for (avr_io_t *io = avr->io_port; io; io = io->next)
    if (io->kind && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == '0') return (avr_uart_t *)io;
  return NULL;
}

static int uart_input_full(const avr_uart_t *u) {
  return u->input.read == ((u->input.write + 1) & (uart_fifo_fifo_size - 1));
}

static uint64_t hist[FLASH_WORDS];

static void usage(void) {
  fprintf(stderr,
          "usage: telearm-profile --elf FILE --line TEXT [--between TEXT] [--lines N] [--baud N] "
          "[--busy-port B|C|D] [--busy-bit 0..7]\n");
  exit(2);
}

/* Runs until `cycle`, or until the line `text` has gone in and 3 ms after it when text is given; adds the
   busy cycles to *busy and to hist when count is set. */
static void run(avr_t *avr, avr_irq_t *uart_in, avr_uart_t *u0, uint64_t byte_cycles, const char *text,
                int count, uint16_t port_addr, uint8_t busy_mask, uint64_t *busy) {
  size_t pos = 0, len = text ? strlen(text) : 0;
  uint64_t next_rx = 0, end = 0;
  for (;;) {
    if (pos < len && avr->cycle >= next_rx && (avr->data[0xC1] & 0x10) && !uart_input_full(u0)) {
      avr_raise_irq(uart_in, (uint8_t)text[pos++]);
      next_rx = avr->cycle + byte_cycles;
      if (pos == len) end = avr->cycle + 16000ull * 3;
    }
    if (pos == len && avr->cycle >= end) return;
    const uint32_t pc = avr->pc;
    const uint64_t c0 = avr->cycle;
    const int high = (avr->data[port_addr] & busy_mask) != 0;
    int state = avr_run(avr);
    if (state == cpu_Done || state == cpu_Crashed) {
      fprintf(stderr, "telearm-profile: the simulated CPU stopped (state %d)\n", state);
      exit(3);
    }
    if (high && count) {
      hist[(pc / 2u) % FLASH_WORDS] += avr->cycle - c0;
      *busy += avr->cycle - c0;
    }
  }
}

int main(int argc, char **argv) {
  const char *elf = NULL, *line = NULL, *between = NULL;
  unsigned long baud = 115200ul, lines = 20;
  char busy_port = 'B';
  unsigned busy_bit = 5;
  static const struct option opts[] = {{"elf", required_argument, 0, 'e'},       {"line", required_argument, 0, 'l'},
                                       {"between", required_argument, 0, 'w'},   {"lines", required_argument, 0, 'n'},
                                       {"baud", required_argument, 0, 'b'},      {"busy-port", required_argument, 0, 'p'},
                                       {"busy-bit", required_argument, 0, 'i'}, {0, 0, 0, 0}};
  int c;
  while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
    switch (c) {
      case 'e': elf = optarg; break;
      case 'l': line = optarg; break;
      case 'w': between = optarg; break;
      case 'n': lines = strtoul(optarg, NULL, 10); break;
      case 'b': baud = strtoul(optarg, NULL, 10); break;
      case 'p': busy_port = optarg[0]; break;
      case 'i': busy_bit = (unsigned)strtoul(optarg, NULL, 10); break;
      default: usage();
    }
  }
  if (!elf || !line || baud == 0 || lines == 0 || busy_bit > 7) usage();
  /* PORTB, PORTC, PORTD at data addresses 0x25, 0x28, 0x2B */
  const uint16_t port_addr = busy_port == 'B' ? 0x25 : (busy_port == 'C' ? 0x28 : 0x2B);

  /* simavr's loader talks on stdout */
  fflush(stdout);
  int saved_stdout = dup(1);
  dup2(2, 1);
  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf, &fw) != 0) {
    fprintf(stderr, "telearm-profile: cannot read %s\n", elf);
    return 1;
  }
  snprintf(fw.mmcu, sizeof fw.mmcu, "%s", "atmega328p");
  fw.frequency = 16000000u;
  avr_t *avr = avr_make_mcu_by_name(fw.mmcu);
  if (!avr) return 1;
  avr_init(avr);
  avr_load_firmware(avr, &fw);
  avr->frequency = 16000000u;
  avr->log = 1;
  uint32_t flags = 0;
  avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  avr_irq_t *uart_in = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  avr_uart_t *u0 = find_uart0(avr);
  if (!u0) return 1;
  fflush(stdout);
  dup2(saved_stdout, 1);
  close(saved_stdout);

  const uint64_t byte_cycles = (16000000ull * 10u + baud - 1u) / baud;
  uint64_t ignored = 0;
  run(avr, uart_in, u0, byte_cycles, "<V>\n", 0, port_addr, (uint8_t)(1u << busy_bit), &ignored);
  for (unsigned long k = 0; k < lines; ++k) {
    /* a pause of 37 ms plus a phase step of 1.03 ms a round: the rounds walk across the 20 ms frame */
    uint64_t until = avr->cycle + 16000ull * 37u + (uint64_t)k * 16480u;
    while (avr->cycle < until) avr_run(avr);
    if (between) {
      run(avr, uart_in, u0, byte_cycles, between, 0, port_addr, (uint8_t)(1u << busy_bit), &ignored);
      until = avr->cycle + 16000ull * 37u;
      while (avr->cycle < until) avr_run(avr);
    }
    uint64_t busy = 0;
    run(avr, uart_in, u0, byte_cycles, line, 1, port_addr, (uint8_t)(1u << busy_bit), &busy);
    printf("L %lu %llu\n", k, (unsigned long long)busy);
    for (unsigned i = 0; i < FLASH_WORDS; ++i)
      if (hist[i]) printf("A %lu %x %llu\n", k, i * 2u, (unsigned long long)hist[i]);
    memset(hist, 0, sizeof hist);
  }
  return 0;
}
