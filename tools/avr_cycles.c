/*
 * tools/avr_cycles.c - run a benchmark ELF in simavr until it sleeps with interrupts off, then
 * print the uint16 array at a data address (from avr-nm) under the names given.
 * Usage: avr_cycles ELF MCU HEX_ADDR name1 [name2 ...]     (prints "name value" lines)
 */
#include <stdio.h>
#include <stdlib.h>

#include <sim_avr.h>
#include <sim_elf.h>

int main(int argc, char **argv)
{
    if (argc < 5) {
        fprintf(stderr, "usage: %s ELF MCU HEX_ADDR name...\n", argv[0]);
        return 2;
    }
    elf_firmware_t fw = {0};
    if (elf_read_firmware(argv[1], &fw) != 0) {
        fprintf(stderr, "avr_cycles: cannot read %s\n", argv[1]);
        return 2;
    }
    avr_t *avr = avr_make_mcu_by_name(argv[2]);
    if (avr == NULL) {
        return 2;
    }
    avr_init(avr);
    avr->frequency = 16000000;
    avr_load_firmware(avr, &fw);
    int state = cpu_Running;
    while (state != cpu_Done && state != cpu_Crashed && avr->cycle < 200000000ULL) {
        state = avr_run(avr);
    }
    if (state != cpu_Done) {
        fprintf(stderr, "avr_cycles: simulation did not finish (state %d)\n", state);
        return 1;
    }
    const unsigned addr = (unsigned)(strtoul(argv[3], NULL, 16) & 0xFFFFu);
    for (int i = 4; i < argc; ++i) {
        const unsigned a = addr + 2u * (unsigned)(i - 4);
        printf("%s %u\n", argv[i], (unsigned)(avr->data[a] | (avr->data[a + 1] << 8)));
    }
    return 0;
}
