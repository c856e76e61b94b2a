/* pil_chip.c - chip loading; see pil_chip.h. */
#include "pil_chip.h"

#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "avr_extint.h"
#include "avr_uart.h"
#include "sim_elf.h"

static int g_verbose;

static void chip_logger(avr_t *avr, const int level, const char *format, va_list ap)
{
    (void)avr;
    if (level == LOG_ERROR || level == LOG_WARNING || (g_verbose && level <= LOG_TRACE)) {
        vfprintf(stderr, format, ap);
    }
}

void pil_chip_logger(int verbose)
{
    g_verbose = verbose;
    avr_global_logger_set(chip_logger);
}

void pil_uart_quiet(avr_t *avr, char name)
{
    uint32_t flags = 0;
    if (avr_ioctl(avr, AVR_IOCTL_UART_GET_FLAGS(name), &flags) != 0) {
        return;
    }
    flags &= ~(uint32_t)(AVR_UART_FLAG_STDIO | AVR_UART_FLAG_POLL_SLEEP);
    avr_ioctl(avr, AVR_IOCTL_UART_SET_FLAGS(name), &flags);
}

static void sleep_noop(avr_t *avr, avr_cycle_count_t how_long)
{
    (void)avr;
    (void)how_long;
}

avr_t *pil_chip_load(const char *who, const char *path, const char *mcu, uint32_t f_hz)
{
    elf_firmware_t fw;
    memset(&fw, 0, sizeof fw);
    if (elf_read_firmware(path, &fw) != 0) {
        fprintf(stderr, "%s: cannot read ELF %s\n", who, path);
        return NULL;
    }
    if (fw.mmcu[0] != '\0' && strcmp(fw.mmcu, mcu) != 0) {
        fprintf(stderr, "%s: %s is built for %s, expected %s\n", who, path, fw.mmcu, mcu);
        return NULL;
    }
    avr_t *avr = avr_make_mcu_by_name(mcu);
    if (avr == NULL) {
        fprintf(stderr, "%s: simavr has no core %s\n", who, mcu);
        return NULL;
    }
    avr_init(avr);
    avr->log = LOG_ERROR;
    avr->frequency = f_hz;
    avr_load_firmware(avr, &fw);
    avr->frequency = f_hz;
    avr->sleep = sleep_noop;
    for (uint8_t i = 0; i < 8; i++) {
        avr_extint_set_strict_lvl_trig(avr, i, 0);
    }
    for (char u = '0'; u <= '3'; u++) {
        pil_uart_quiet(avr, u);
    }
    return avr;
}
