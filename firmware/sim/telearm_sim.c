/*
 * telearm-sim: runs the real telearm firmware ELF in simavr (ATmega328P, 16 MHz), exposes its USART0
 * as a pseudo-terminal and logs every pin change with its cycle count.
 *
 *   telearm-sim --elf build/telearm-fw.elf --log pins.log [--no-throttle] [--freq HZ] [--mcu NAME]
 *               [--baud N] [--irq-off-over CYCLES]
 *
 * stdout, first line: the pty path (e.g. /dev/pts/7); nothing else is written to stdout.
 * The log (one event a line, flushed every millisecond of simulated time):
 *   <cycle> <monotonic_ns> P <port> <bit> <level>   a pin of port B, C or D changed
 *   <cycle> <monotonic_ns> R <byte, 2 hex digits>   a byte from the pty entered the UART
 *   <cycle> <monotonic_ns> T <byte, 2 hex digits>   the UART sent a byte to the pty
 *   <cycle> <monotonic_ns> H                        heartbeat, every 10 ms of simulated time
 *   <cycle> <monotonic_ns> X                        the MCU reset (e.g. by its watchdog); the pins
 *                                                   driven high are logged low at this cycle
 *   <cycle> <monotonic_ns> I <pc, hex> <cycles>     only with --irq-off-over: interrupts were off for
 *                                                   more than CYCLES, ending at <cycle>; <pc> is where
 *                                                   that began: an interrupt vector's address (byte
 *                                                   address, 4 bytes a vector) or the instruction
 *                                                   that cleared the I flag (cli, an SREG restore)
 * monotonic_ns is CLOCK_MONOTONIC, the clock Python's time.monotonic_ns() reads.
 *
 * Bytes from the host are fed to the UART at the wire rate (10 bits a byte at --baud, default 115200:
 * give the firmware's baud) and only while simavr's UART input FIFO has room. simavr paces delivery
 * itself (the next RXC comes one byte time after the firmware read UDR0, counted as 11 bits), so a
 * continuous stream stays continuous at simavr's rate and a slow firmware shows as its own RX ring
 * overflowing, never as lost bytes here. (simavr's XON is only raised when the firmware reads UCSR0A,
 * which this firmware never does, so XON/XOFF would stall a long stream for good.) The simulation is throttled to wall-clock time (it never runs ahead by
 * more than 2 ms) so baud rates and millisecond timeouts mean what they say.
 * The pty is made here with openpty(); simavr's uart_pty part is not used (it spawns a thread and
 * a fixed /tmp symlink, which parallel test runs would share).
 */
#define _GNU_SOURCE
#include <errno.h>
#include <fcntl.h>
#include <getopt.h>
#include <pty.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/prctl.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include "avr_ioport.h"
#include "avr_uart.h"
#include "sim_avr.h"
#include "sim_elf.h"
#include "sim_irq.h"

static FILE *g_log;
static avr_t *g_avr;
static int g_master = -1;
static volatile sig_atomic_t g_stop;
static unsigned long g_tx_dropped;

/* USART0's model: its input FIFO tells whether the next byte fits */
static avr_uart_t *find_uart0(avr_t *avr) {
  for (avr_io_t *io = avr->io_port; io; io = io->next) {
    if (io->kind && strcmp(io->kind, "uart") == 0 && ((avr_uart_t *)io)->name == '0') return (avr_uart_t *)io;
  }
  return NULL;
}

/* simavr's header declares the FIFO but defines its accessors only inside libsimavr: the same test */
static int uart_input_full(const avr_uart_t *u) {
  return u->input.read == ((u->input.write + 1) & (uart_fifo_fifo_size - 1));
}

static uint64_t mono_ns(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return (uint64_t)ts.tv_sec * 1000000000ull + (uint64_t)ts.tv_nsec;
}

/* --irq-off-over: how long the I flag stays clear, and where each such stretch began. An ISR that
   delays another one's deadline shows here, cycle-exact, whatever the phase it happened at. */
static uint64_t g_irq_off_over;
static int g_i_was = 0;
static uint64_t g_off_since;
static uint32_t g_off_pc;

static void irq_track(uint32_t pc_before) {
  const int i_now = g_avr->sreg[S_I] != 0;
  if (g_i_was && !i_now) {
    g_off_since = g_avr->cycle;
    /* simavr enters an interrupt by setting the PC to its vector (vector table: 4 bytes an entry) */
    g_off_pc = g_avr->pc < 26u * 4u && (g_avr->pc & 3u) == 0 ? g_avr->pc : pc_before;
  } else if (!g_i_was && i_now && g_avr->cycle - g_off_since > g_irq_off_over) {
    fprintf(g_log, "%llu %llu I %x %llu\n", (unsigned long long)g_avr->cycle, (unsigned long long)mono_ns(),
            g_off_pc, (unsigned long long)(g_avr->cycle - g_off_since));
  }
  g_i_was = i_now;
}

static void on_signal(int sig) {
  (void)sig;
  g_stop = 1;
}

static void pin_changed(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  uintptr_t p = (uintptr_t)param;
  fprintf(g_log, "%llu %llu P %c %u %u\n", (unsigned long long)g_avr->cycle, (unsigned long long)mono_ns(),
          (char)(p >> 8), (unsigned)(p & 0xff), value ? 1u : 0u);
}

/* A reset tri-states every pin at once, so the servo lines stop being driven: log them low here. simavr
 * clears the port registers without raising the pin IRQs, so otherwise a pulse high at the reset would
 * only end when the restarted firmware first writes its port. */
static void (*g_core_reset)(struct avr_t *avr);
static avr_irq_t *g_pins[3][8];

static void on_reset(struct avr_t *avr) {
  if (g_core_reset) g_core_reset(avr);
  fprintf(g_log, "%llu %llu X\n", (unsigned long long)avr->cycle, (unsigned long long)mono_ns());
  for (unsigned i = 0; i < 3; ++i)
    for (unsigned bit = 0; bit < 8; ++bit)
      if (g_pins[i][bit] && g_pins[i][bit]->value) avr_raise_irq(g_pins[i][bit], 0);
}

static void uart_out(struct avr_irq_t *irq, uint32_t value, void *param) {
  (void)irq;
  (void)param;
  uint8_t b = (uint8_t)value;
  fprintf(g_log, "%llu %llu T %02x\n", (unsigned long long)g_avr->cycle, (unsigned long long)mono_ns(), b);
  if (write(g_master, &b, 1) != 1) ++g_tx_dropped;
}

static void usage(void) {
  fprintf(stderr,
          "usage: telearm-sim --elf FILE --log FILE [--no-throttle] [--freq HZ] [--mcu NAME] [--baud N]"
          " [--irq-off-over CYCLES]\n");
  exit(2);
}

int main(int argc, char **argv) {
  const char *elf = NULL, *logpath = NULL, *mcu = "atmega328p";
  unsigned long freq = 16000000ul, baud = 115200ul;
  int throttle = 1;
  static const struct option opts[] = {{"elf", required_argument, 0, 'e'},  {"log", required_argument, 0, 'l'},
                                       {"mcu", required_argument, 0, 'm'},  {"freq", required_argument, 0, 'f'},
                                       {"baud", required_argument, 0, 'b'}, {"no-throttle", no_argument, 0, 'n'},
                                       {"irq-off-over", required_argument, 0, 'i'}, {0, 0, 0, 0}};
  int c;
  while ((c = getopt_long(argc, argv, "", opts, NULL)) != -1) {
    switch (c) {
      case 'e': elf = optarg; break;
      case 'l': logpath = optarg; break;
      case 'm': mcu = optarg; break;
      case 'f': freq = strtoul(optarg, NULL, 10); break;
      case 'b': baud = strtoul(optarg, NULL, 10); break;
      case 'n': throttle = 0; break;
      case 'i': g_irq_off_over = strtoull(optarg, NULL, 10); break;
      default: usage();
    }
  }
  if (!elf || !logpath || freq == 0 || baud == 0) usage();

  prctl(PR_SET_PDEATHSIG, SIGTERM);  // never outlive the test that started us
  signal(SIGTERM, on_signal);
  signal(SIGINT, on_signal);
  signal(SIGPIPE, SIG_IGN);

  g_log = fopen(logpath, "w");
  if (!g_log) {
    perror(logpath);
    return 1;
  }

  /* simavr's loader talks on stdout: point fd 1 at stderr until the pty path is printed */
  fflush(stdout);
  int saved_stdout = dup(1);
  dup2(2, 1);

  elf_firmware_t fw;
  memset(&fw, 0, sizeof fw);
  if (elf_read_firmware(elf, &fw) != 0) {
    fprintf(stderr, "telearm-sim: cannot read %s\n", elf);
    return 1;
  }
  snprintf(fw.mmcu, sizeof fw.mmcu, "%s", mcu);
  fw.frequency = (uint32_t)freq;
  g_avr = avr_make_mcu_by_name(fw.mmcu);
  if (!g_avr) {
    fprintf(stderr, "telearm-sim: unknown mcu %s\n", mcu);
    return 1;
  }
  avr_init(g_avr);
  avr_load_firmware(g_avr, &fw);
  g_avr->frequency = (uint32_t)freq;
  g_avr->log = 1;  // errors only

  /* the pty */
  int slave = -1;
  char name[128];
  if (openpty(&g_master, &slave, name, NULL, NULL) != 0) {
    perror("openpty");
    return 1;
  }
  struct termios tio;
  tcgetattr(slave, &tio);
  cfmakeraw(&tio);  // no echo, no line discipline: bytes are bytes
  tcsetattr(slave, TCSANOW, &tio);
  fcntl(g_master, F_SETFL, fcntl(g_master, F_GETFL) | O_NONBLOCK);
  /* keep `slave` open: the master then never reads EIO between two host connections */

  /* the UART: no stdio echo, no sleeping on polls */
  uint32_t flags = 0;
  avr_ioctl(g_avr, AVR_IOCTL_UART_GET_FLAGS('0'), &flags);
  flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
  avr_ioctl(g_avr, AVR_IOCTL_UART_SET_FLAGS('0'), &flags);
  avr_irq_t *uart_in = avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_INPUT);
  avr_irq_register_notify(avr_io_getirq(g_avr, AVR_IOCTL_UART_GETIRQ('0'), UART_IRQ_OUTPUT), uart_out, NULL);
  avr_uart_t *uart0 = find_uart0(g_avr);
  if (!uart0) {
    fprintf(stderr, "telearm-sim: no USART0 in %s\n", mcu);
    return 1;
  }

  /* every pin of ports B, C, D */
  const char ports[] = {'B', 'C', 'D'};
  for (unsigned i = 0; i < sizeof ports; ++i) {
    for (unsigned bit = 0; bit < 8; ++bit) {
      avr_irq_t *irq = avr_io_getirq(g_avr, AVR_IOCTL_IOPORT_GETIRQ(ports[i]), (int)bit);
      if (irq) avr_irq_register_notify(irq, pin_changed, (void *)(uintptr_t)(((unsigned)ports[i] << 8) | bit));
      g_pins[i][bit] = irq;
    }
  }
  g_core_reset = g_avr->reset; /* avr_init's own reset has run: from here on every reset is logged */
  g_avr->reset = on_reset;

  fflush(stdout);
  dup2(saved_stdout, 1);
  close(saved_stdout);
  printf("%s\n", name);
  fflush(stdout);

  const uint64_t poll_cycles = freq / 1000u;            /* 1 ms */
  const uint64_t beat_cycles = freq / 100u;             /* 10 ms */
  const uint64_t byte_cycles = (freq * 10u + baud - 1u) / baud;  /* 10 bits a byte */
  uint8_t rx[4096];
  size_t rx_len = 0, rx_pos = 0;
  uint64_t next_poll = 0, next_beat = 0, next_rx = 0;
  const uint64_t t0 = mono_ns();
  int state = cpu_Running;
  while (!g_stop) {
    const uint32_t pc_before = g_avr->pc;
    state = avr_run(g_avr);
    if (g_irq_off_over) irq_track(pc_before);
    if (state == cpu_Done || state == cpu_Crashed) break;
    const uint64_t cyc = g_avr->cycle;
    /* hold host bytes until the firmware has enabled its receiver (UCSR0B.RXEN0, data address 0xC1):
       a real board would drop them, a test wants them delivered */
    if (rx_pos < rx_len && cyc >= next_rx && (g_avr->data[0xC1] & 0x10) && !uart_input_full(uart0)) {
      uint8_t b = rx[rx_pos++];
      fprintf(g_log, "%llu %llu R %02x\n", (unsigned long long)cyc, (unsigned long long)mono_ns(), b);
      avr_raise_irq(uart_in, b);
      next_rx = cyc + byte_cycles;
    }
    if (cyc < next_poll) continue;
    next_poll = cyc + poll_cycles;
    if (rx_pos > 0) { /* keep what is left at the front, so a long stream never waits for a refill */
      memmove(rx, rx + rx_pos, rx_len - rx_pos);
      rx_len -= rx_pos;
      rx_pos = 0;
    }
    if (rx_len < sizeof rx) {
      ssize_t n = read(g_master, rx + rx_len, sizeof rx - rx_len);
      if (n > 0) rx_len += (size_t)n;
    }
    if (cyc >= next_beat) {
      fprintf(g_log, "%llu %llu H\n", (unsigned long long)cyc, (unsigned long long)mono_ns());
      next_beat = cyc + beat_cycles;
    }
    fflush(g_log);
    if (throttle) {
      uint64_t sim_ns = (uint64_t)((double)cyc * 1e9 / (double)freq);
      uint64_t wall_ns = mono_ns() - t0;
      if (sim_ns > wall_ns + 2000000ull) {
        uint64_t d = sim_ns - wall_ns;
        struct timespec ts = {(time_t)(d / 1000000000ull), (long)(d % 1000000000ull)};
        nanosleep(&ts, NULL);
      }
    }
  }
  fflush(g_log);
  uint64_t wall = mono_ns() - t0;
  fprintf(stderr, "telearm-sim: %s after %.3f s simulated, %.3f s wall; %lu tx bytes dropped\n",
          state == cpu_Crashed ? "crashed" : "stopped", (double)g_avr->cycle / (double)freq, (double)wall / 1e9,
          g_tx_dropped);
  fclose(g_log);
  return state == cpu_Crashed ? 3 : 0;
}
