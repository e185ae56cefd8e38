/* bench.h on the host: files and text through stdio; no stack measurement. */
#include <stdio.h>

#include "bench.h"

long bench_read_file(const char *path, void *buf, size_t cap)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        return -1;
    }
    const size_t n = fread(buf, 1, cap, f);
    const int more = fgetc(f) != EOF;
    fclose(f);
    return more ? -1 : (long)n;
}

int bench_write_file(const char *path, const void *buf, size_t n)
{
    FILE *f = fopen(path, "wb");
    if (!f) {
        return -1;
    }
    const size_t w = fwrite(buf, 1, n, f);
    return (fclose(f) == 0 && w == n) ? 0 : -1;
}

void bench_print(const char *s)
{
    puts(s);
}

void bench_mark_begin(void) {}

void bench_mark_end(void) {}

uintptr_t bench_stack_paint(void)
{
    return 0;
}

uintptr_t bench_stack_low(void)
{
    return 0;
}
