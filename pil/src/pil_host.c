/* pil_host.c - host side of the master's USART0; see pil_host.h. */
#define _DEFAULT_SOURCE
#include "pil_host.h"

#include <errno.h>
#include <fcntl.h>
#include <pty.h>
#include <stdlib.h>
#include <string.h>
#include <termios.h>
#include <unistd.h>

#include "pil_uart_link.h"
#include "sim_io.h"

static uint8_t maybe_corrupt(pil_host_t *h, uint8_t b)
{
    if (h->corrupt_rate <= 0.0) {
        return b;
    }
    uint64_t z = (h->rng += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    z ^= z >> 31;
    if ((double)(z >> 11) * (1.0 / 9007199254740992.0) < h->corrupt_rate) {
        h->bytes_corrupted++;
        return (uint8_t)(b ^ (1u << (z & 7u)));
    }
    return b;
}

static avr_cycle_count_t host_pump(avr_t *avr, avr_cycle_count_t when, void *param)
{
    pil_host_t *h = param;
    (void)avr;
    if (h->tx_head == h->tx_tail) {
        h->pump_running = 0;
        return 0;
    }
    if (!h->xoff) {
        avr_raise_irq(h->input, maybe_corrupt(h, h->tx[h->tx_head]));
        h->tx_head = (h->tx_head + 1u) % PIL_HOST_BUF;
        h->bytes_to_master++;
    }
    avr_uart_t *u = pil_uart_find(h->avr, h->uart);
    return when + (u ? u->cycles_per_byte : 1600u);
}

static void queue_bytes(pil_host_t *h, const uint8_t *b, uint32_t n)
{
    for (uint32_t i = 0; i < n; i++) {
        uint32_t next = (h->tx_tail + 1u) % PIL_HOST_BUF;
        if (next == h->tx_head) {
            h->bytes_lost++;
            continue;
        }
        h->tx[h->tx_tail] = b[i];
        h->tx_tail = next;
    }
    if (!h->pump_running && h->tx_head != h->tx_tail) {
        h->pump_running = 1;
        avr_cycle_timer_register(h->avr, 1, host_pump, h);
    }
}

static void on_output(struct avr_irq_t *irq, uint32_t value, void *param)
{
    pil_host_t *h = param;
    (void)irq;
    h->bytes_from_master++;
    if (h->rx_len < PIL_HOST_BUF) {
        h->rx[h->rx_len++] = maybe_corrupt(h, (uint8_t)value);
    } else {
        h->bytes_lost++;
    }
}

static void on_xon(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    (void)value;
    ((pil_host_t *)param)->xoff = 0;
}

static void on_xoff(struct avr_irq_t *irq, uint32_t value, void *param)
{
    (void)irq;
    ((pil_host_t *)param)->xoff = value != 0;
}

static int hexval(int c)
{
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
}

static int load_script(pil_host_t *h, const char *path)
{
    FILE *f = fopen(path, "r");
    if (f == NULL) {
        fprintf(stderr, "mecanav-pil: cannot open host script %s: %s\n", path, strerror(errno));
        return -1;
    }
    h->msgs = calloc(PIL_HOST_SCRIPT_MAX, sizeof(*h->msgs));
    h->pool = malloc(1u << 20);
    uint32_t used = 0;
    char line[8192];
    int lineno = 0;
    while (fgets(line, sizeof line, f) != NULL) {
        lineno++;
        char *p = line;
        while (*p == ' ' || *p == '\t') p++;
        if (*p == '#' || *p == '\n' || *p == '\0') continue;
        char *end;
        double t = strtod(p, &end);
        if (end == p || h->msg_count >= PIL_HOST_SCRIPT_MAX) {
            fprintf(stderr, "mecanav-pil: %s:%d: expected '<t_s> <hex>'\n", path, lineno);
            fclose(f);
            return -1;
        }
        p = end;
        while (*p == ' ' || *p == '\t') p++;
        pil_host_msg_t *m = &h->msgs[h->msg_count];
        m->t_s = t;
        m->offset = used;
        m->len = 0;
        while (hexval(p[0]) >= 0 && hexval(p[1]) >= 0 && used < (1u << 20)) {
            h->pool[used++] = (uint8_t)(hexval(p[0]) << 4 | hexval(p[1]));
            m->len++;
            p += 2;
        }
        h->msg_count++;
    }
    fclose(f);
    return 0;
}

int pil_host_init(pil_host_t *h, avr_t *avr, char uart, int pty, const char *script_path, const char *log_path)
{
    memset(h, 0, sizeof(*h));
    h->avr = avr;
    h->uart = uart;
    h->pty_master_fd = -1;
    h->pty_slave_fd = -1;
    h->rng = 0x5EEDC0DEull;
    pil_uart_quiet(avr, uart);
    h->input = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_INPUT);
    avr_irq_t *out = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUTPUT);
    avr_irq_t *xon = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUT_XON);
    avr_irq_t *xoff = avr_io_getirq(avr, AVR_IOCTL_UART_GETIRQ(uart), UART_IRQ_OUT_XOFF);
    if (!h->input || !out || !xon || !xoff) {
        fprintf(stderr, "mecanav-pil: the master has no USART%c\n", uart);
        return -1;
    }
    avr_irq_register_notify(out, on_output, h);
    avr_irq_register_notify(xon, on_xon, h);
    avr_irq_register_notify(xoff, on_xoff, h);
    if (pty) {
        struct termios tio;
        if (openpty(&h->pty_master_fd, &h->pty_slave_fd, h->pty_path, NULL, NULL) != 0) {
            fprintf(stderr, "mecanav-pil: openpty failed: %s\n", strerror(errno));
            return -1;
        }
        if (tcgetattr(h->pty_slave_fd, &tio) == 0) {
            cfmakeraw(&tio);
            tcsetattr(h->pty_slave_fd, TCSANOW, &tio);
        }
        fcntl(h->pty_master_fd, F_SETFL, fcntl(h->pty_master_fd, F_GETFL) | O_NONBLOCK);
    }
    if (script_path != NULL && script_path[0] != '\0' && load_script(h, script_path) != 0) {
        return -1;
    }
    if (log_path != NULL && log_path[0] != '\0') {
        h->log = fopen(log_path, "w");
        if (h->log == NULL) {
            fprintf(stderr, "mecanav-pil: cannot write %s: %s\n", log_path, strerror(errno));
            return -1;
        }
    }
    return 0;
}

void pil_host_poll(pil_host_t *h, double t_s)
{
    while (h->msg_next < h->msg_count && h->msgs[h->msg_next].t_s <= t_s) {
        const pil_host_msg_t *m = &h->msgs[h->msg_next++];
        queue_bytes(h, h->pool + m->offset, m->len);
    }
    if (h->pty_master_fd >= 0) {
        uint8_t buf[512];
        ssize_t n;
        while ((n = read(h->pty_master_fd, buf, sizeof buf)) > 0) {
            queue_bytes(h, buf, (uint32_t)n);
        }
    }
    if (h->rx_len > 0) {
        if (h->pty_master_fd >= 0) {
            uint32_t off = 0;
            while (off < h->rx_len) {
                ssize_t n = write(h->pty_master_fd, h->rx + off, h->rx_len - off);
                if (n <= 0) {
                    /* nobody reads the terminal and its buffer is full: the bytes are lost, as on
                     * a serial line without flow control */
                    h->bytes_lost += h->rx_len - off;
                    break;
                }
                off += (uint32_t)n;
            }
        }
        if (h->log != NULL) {
            fprintf(h->log, "%.6f ", t_s);
            for (uint32_t i = 0; i < h->rx_len; i++) {
                fprintf(h->log, "%02x", h->rx[i]);
            }
            fputc('\n', h->log);
        }
        h->rx_len = 0;
    }
}

void pil_host_close(pil_host_t *h)
{
    if (h->log != NULL) {
        fclose(h->log);
        h->log = NULL;
    }
    if (h->pty_master_fd >= 0) close(h->pty_master_fd);
    if (h->pty_slave_fd >= 0) close(h->pty_slave_fd);
    free(h->msgs);
    free(h->pool);
    h->msgs = NULL;
    h->pool = NULL;
}
