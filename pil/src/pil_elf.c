/* pil_elf.c - ELF symbol table through libelf; see pil_elf.h. */
#include "pil_elf.h"

#include <fcntl.h>
#include <gelf.h>
#include <libelf.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

int pil_elf_each_symbol(const char *path, int (*fn)(const pil_elf_sym_t *sym, void *ctx), void *ctx)
{
    if (elf_version(EV_CURRENT) == EV_NONE) {
        fprintf(stderr, "pil_elf: libelf is out of date\n");
        return -1;
    }
    int fd = open(path, O_RDONLY);
    if (fd < 0) {
        fprintf(stderr, "pil_elf: cannot open %s\n", path);
        return -1;
    }
    Elf *e = elf_begin(fd, ELF_C_READ, NULL);
    int rc = -1;
    if (e != NULL && elf_kind(e) == ELF_K_ELF) {
        Elf_Scn *scn = NULL;
        while ((scn = elf_nextscn(e, scn)) != NULL) {
            GElf_Shdr sh;
            if (gelf_getshdr(scn, &sh) == NULL || sh.sh_type != SHT_SYMTAB || sh.sh_entsize == 0) {
                continue;
            }
            Elf_Data *d = elf_getdata(scn, NULL);
            size_t n = d ? sh.sh_size / sh.sh_entsize : 0;
            rc = 0;
            for (size_t i = 0; i < n; i++) {
                GElf_Sym s;
                if (gelf_getsym(d, (int)i, &s) == NULL) {
                    continue;
                }
                const char *name = elf_strptr(e, sh.sh_link, s.st_name);
                if (name == NULL || name[0] == '\0') {
                    continue;
                }
                uint64_t flags = 0;
                if (s.st_shndx != SHN_UNDEF && s.st_shndx < SHN_LORESERVE) {
                    GElf_Shdr in;
                    Elf_Scn *sec = elf_getscn(e, s.st_shndx);
                    if (sec != NULL && gelf_getshdr(sec, &in) != NULL) {
                        flags = in.sh_flags;
                    }
                }
                const pil_elf_sym_t sym = {name, (uint32_t)s.st_value, (uint32_t)s.st_size,
                                           (flags & SHF_EXECINSTR) != 0, (flags & SHF_WRITE) != 0};
                if (fn(&sym, ctx) != 0) {
                    break;
                }
            }
            break;
        }
    }
    if (rc != 0) {
        fprintf(stderr, "pil_elf: %s is not an ELF file with a symbol table\n", path);
    }
    if (e != NULL) {
        elf_end(e);
    }
    close(fd);
    return rc;
}

typedef struct find_ctx {
    const char *name;
    uint32_t value, size;
    int found;
} find_ctx_t;

static int find_one(const pil_elf_sym_t *sym, void *ctx)
{
    find_ctx_t *f = ctx;
    if (strcmp(sym->name, f->name) == 0) {
        f->value = sym->value;
        f->size = sym->size;
        f->found = 1;
        return 1;
    }
    return 0;
}

int pil_elf_symbol(const char *path, const char *name, uint32_t *value, uint32_t *size)
{
    find_ctx_t f = {name, 0, 0, 0};
    if (pil_elf_each_symbol(path, find_one, &f) != 0) {
        return -1;
    }
    if (f.found) {
        *value = f.value;
        *size = f.size;
    }
    return f.found;
}
