/*
 * Replays fuzz inputs through LLVMFuzzerTestOneInput without libFuzzer: every regular file of
 * every directory (or file) given on the command line. Built with the normal compiler under
 * ASan/UBSan by `make fuzz-replay`; a crash or invariant failure aborts with a non-zero status.
 * Prints "N passed, 0 failed" at the end.
 */
#include <dirent.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static long replay_file(const char *path)
{
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        fprintf(stderr, "replay: cannot open %s\n", path);
        exit(2);
    }
    static uint8_t buf[1 << 20];
    size_t n = fread(buf, 1, sizeof buf, f);
    fclose(f);
    LLVMFuzzerTestOneInput(buf, n);
    return 1;
}

int main(int argc, char **argv)
{
    long files = 0;
    for (int a = 1; a < argc; ++a) {
        struct stat st;
        if (stat(argv[a], &st) != 0) {
            fprintf(stderr, "replay: no such path %s\n", argv[a]);
            return 2;
        }
        if (!S_ISDIR(st.st_mode)) {
            files += replay_file(argv[a]);
            continue;
        }
        DIR *dir = opendir(argv[a]);
        if (dir == NULL) {
            return 2;
        }
        struct dirent *e;
        while ((e = readdir(dir)) != NULL) {
            char path[4096];
            snprintf(path, sizeof path, "%s/%s", argv[a], e->d_name);
            if (stat(path, &st) == 0 && S_ISREG(st.st_mode)) {
                files += replay_file(path);
            }
        }
        closedir(dir);
    }
    if (files == 0) {
        fprintf(stderr, "replay: no input files\n");
        return 2;
    }
    printf("fuzz-replay: %ld passed, 0 failed\n", files);
    return 0;
}
