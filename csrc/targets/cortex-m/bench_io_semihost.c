/* bench.h on the emulated target: files and text through semihosting, the stack painted by
 * startup.c's pattern. */
#include "bench.h"
#include "semihost.h"
#include "startup.h"

extern uint32_t __stack_bottom;
#define STACK_PAINT 0xC5AC5AC5u

long bench_read_file(const char *path, void *buf, size_t cap)
{
    const int fd = semihost_open(path, "rb");
    if (fd < 0) {
        return -1;
    }
    const long len = semihost_flen(fd);
    const int ok = len >= 0 && (size_t)len <= cap && semihost_read(fd, buf, (size_t)len) == 0;
    semihost_close(fd);
    return ok ? len : -1;
}

int bench_write_file(const char *path, const void *buf, size_t n)
{
    const int fd = semihost_open(path, "wb");
    if (fd < 0) {
        return -1;
    }
    const int st = semihost_write(fd, buf, n);
    return (semihost_close(fd) == 0 && st == 0) ? 0 : -1;
}

void bench_print(const char *s)
{
    semihost_puts(s);
    semihost_puts("\n");
}

void eha_target_exit(int code)
{
    semihost_exit(code);
}

__attribute__((noinline)) void bench_mark_begin(void)
{
    __asm__ volatile("" ::: "memory");
}

__attribute__((noinline)) void bench_mark_end(void)
{
    __asm__ volatile("" ::: "memory");
}

__attribute__((noinline)) uintptr_t bench_stack_paint(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    /* This function's frame is below the caller's; leave 64 bytes of margin under it. */
    for (uint32_t *d = &__stack_bottom; (uintptr_t)(d + 16) < sp; ++d) {
        *d = STACK_PAINT;
    }
    return sp;
}

uintptr_t bench_stack_low(void)
{
    const uint32_t *p = &__stack_bottom;
    while (*p == STACK_PAINT) {
        ++p;
    }
    return (uintptr_t)p;
}
