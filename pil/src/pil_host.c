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

static uint8_t to_master(void *ctx, uint8_t b)
{
    pil_host_t *h = ctx;
    h->bytes_to_master++;
    return maybe_corrupt(h, b);
}

static void queue_bytes(pil_host_t *h, const uint8_t *b, uint32_t n)
{
    uint64_t lost = h->port.bytes_lost;
    pil_uart_port_send(&h->port, b, n);
    h->bytes_lost += h->port.bytes_lost - lost;
}

static void from_master(void *ctx, uint8_t byte)
{
    pil_host_t *h = ctx;
    h->bytes_from_master++;
    if (h->rx_len < PIL_HOST_BUF) {
        h->rx[h->rx_len++] = maybe_corrupt(h, byte);
    } else {
        h->bytes_lost++;
    }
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
    if (pil_uart_port_init(&h->port, avr, uart, from_master, h) != 0) {
        fprintf(stderr, "mecanav-pil: the master has no USART%c\n", uart);
        return -1;
    }
    h->port.to_chip = to_master;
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
