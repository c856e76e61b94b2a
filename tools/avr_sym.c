/*
 * tools/avr_sym.c - avr-sym: symbols of an AVR ELF file (pil/src/pil_elf.c, libelf), for callers
 * that are not C (python/mecanav/pil.py locates the firmware's diagnostic structs with it).
 * Usage: avr-sym ELF NAME...   one line per name: "NAME VALUE_HEX SIZE KIND", KIND code, data
 * (RAM; its data-space address is VALUE & 0xFFFF) or other. Exit 1 if a name is missing, 2 if
 * the file cannot be read.
 */
#include <stdio.h>
#include <string.h>

#include "pil_elf.h"

typedef struct want {
    char **names;
    int count, found;
} want_t;

static int print_wanted(const pil_elf_sym_t *s, void *ctx)
{
    want_t *w = ctx;
    for (int i = 0; i < w->count; i++) {
        if (w->names[i] != NULL && strcmp(w->names[i], s->name) == 0) {
            printf("%s %x %u %s\n", s->name, (unsigned)s->value, (unsigned)s->size,
                   s->is_code ? "code" : (s->is_data ? "data" : "other"));
            w->names[i] = NULL;
            w->found++;
        }
    }
    return w->found == w->count;
}

int main(int argc, char **argv)
{
    if (argc < 3) {
        fprintf(stderr, "usage: avr-sym ELF NAME...\n");
        return 2;
    }
    want_t w = {argv + 2, argc - 2, 0};
    if (pil_elf_each_symbol(argv[1], print_wanted, &w) != 0) {
        return 2;
    }
    for (int i = 0; i < w.count; i++) {
        if (w.names[i] != NULL) {
            fprintf(stderr, "avr-sym: no symbol %s in %s\n", w.names[i], argv[1]);
        }
    }
    return w.found == w.count ? 0 : 1;
}
