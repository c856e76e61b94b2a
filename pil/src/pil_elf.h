/*
 * pil_elf.h - symbols of an AVR ELF file, read from its symbol table with libelf: the one symbol
 * lookup of the simavr harnesses (mecanav-pil, the firmware tests, the cycle benches) and of the
 * `avr-sym` tool that the Python side and the make recipes call.
 *
 * Addresses are the ELF's own: avr-gcc puts RAM at 0x800000 + data address and EEPROM at
 * 0x810000; pil_elf_data_addr() gives the data-space address simavr indexes avr->data with.
 */
#ifndef PIL_ELF_H
#define PIL_ELF_H

#include <stdint.h>

typedef struct pil_elf_sym {
    const char *name;
    uint32_t value;         /* st_value: flash byte address, or 0x800000 + data address */
    uint32_t size;          /* st_size in bytes */
    int is_code;            /* defined in an executable section (avr-nm types T, t, W) */
    int is_data;            /* defined in a writable section (RAM: avr-nm types B, b, D, d) */
} pil_elf_sym_t;

/* Call fn for every named symbol of the file (the name is valid during the call only); fn
 * returns non-zero to stop. 0 on success, -1 (message on stderr) if the file is not a readable
 * ELF with a symbol table. */
int pil_elf_each_symbol(const char *path, int (*fn)(const pil_elf_sym_t *sym, void *ctx), void *ctx);

/* Value and size of the symbol `name`: 1 if found, 0 if the file has no such symbol, -1 if the
 * file cannot be read. */
int pil_elf_symbol(const char *path, const char *name, uint32_t *value, uint32_t *size);

/* Data-space address of a RAM symbol's value (strips the 0x800000 RAM offset). */
static inline uint32_t pil_elf_data_addr(uint32_t value) { return value & 0xFFFFu; }

#endif
