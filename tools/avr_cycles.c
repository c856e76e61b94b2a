/*
 * tools/avr_cycles.c - run a benchmark ELF in simavr until it sleeps with interrupts off, then
 * print the uint16 array SYMBOL (mn_bench_result in the bench/avr sources) under the names given. The chip
 * and the symbol come from the PIL harness's parts (pil/src/pil_chip.c, pil/src/pil_elf.c).
 * Usage: avr_cycles ELF MCU SYMBOL name1 [name2 ...]     (prints "name value" lines)
 */
#include <stdio.h>
#include <stdlib.h>

#include <sim_avr.h>

#include "pil_chip.h"
#include "pil_elf.h"

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: %s ELF MCU SYMBOL name...\n", argv[0]);
        return 2;
    }
    uint32_t value = 0, size = 0;
    if (pil_elf_symbol(argv[1], argv[3], &value, &size) != 1) {
        fprintf(stderr, "avr_cycles: no symbol %s in %s\n", argv[3], argv[1]);
        return 2;
    }
    if (size < 2u * (uint32_t)(argc - 4)) {
        fprintf(stderr, "avr_cycles: %s holds %u bytes, %d names given\n", argv[3], (unsigned)size, argc - 4);
        return 2;
    }
    pil_chip_logger(0);
    avr_t *avr = pil_chip_load("avr_cycles", argv[1], argv[2], 16000000u);
    if (avr == NULL) {
        return 2;
    }
    int state = cpu_Running;
    while (state != cpu_Done && state != cpu_Crashed && avr->cycle < 200000000ULL) {
        state = avr_run(avr);
    }
    if (state != cpu_Done) {
        fprintf(stderr, "avr_cycles: simulation did not finish (state %d)\n", state);
        return 1;
    }
    const unsigned addr = (unsigned)pil_elf_data_addr(value);
    for (int i = 4; i < argc; ++i) {
        const unsigned a = addr + 2u * (unsigned)(i - 4);
        printf("%s %u\n", argv[i], (unsigned)(avr->data[a] | (avr->data[a + 1] << 8)));
    }
    return 0;
}
