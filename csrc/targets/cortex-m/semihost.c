#include "semihost.h"

#include <string.h>

enum {
    SYS_OPEN = 0x01,
    SYS_CLOSE = 0x02,
    SYS_WRITE0 = 0x04,
    SYS_WRITE = 0x05,
    SYS_READ = 0x06,
    SYS_FLEN = 0x0C,
    SYS_EXIT_EXTENDED = 0x20,
    ADP_STOPPED_APPLICATION_EXIT = 0x20026
};

/* r0 = operation, r1 = argument (a parameter block); the result comes back in r0. */
static int semihost_call(int op, const void *arg)
{
    register int r0 __asm__("r0") = op;
    register const void *r1 __asm__("r1") = arg;
    __asm__ volatile("bkpt 0xAB" : "+r"(r0) : "r"(r1) : "memory");
    return r0;
}

int semihost_open(const char *path, const char *mode)
{
    /* ISO C fopen modes as semihosting numbers them: "rb" = 1, "wb" = 5. */
    const int m = (mode[0] == 'w') ? 5 : 1;
    const unsigned args[3] = { (unsigned)path, (unsigned)m, (unsigned)strlen(path) };
    return semihost_call(SYS_OPEN, args);
}

int semihost_close(int fd)
{
    const unsigned args[1] = { (unsigned)fd };
    return semihost_call(SYS_CLOSE, args);
}

long semihost_flen(int fd)
{
    const unsigned args[1] = { (unsigned)fd };
    return semihost_call(SYS_FLEN, args);
}

int semihost_read(int fd, void *buf, size_t n)
{
    const unsigned args[3] = { (unsigned)fd, (unsigned)buf, (unsigned)n };
    return semihost_call(SYS_READ, args) == 0 ? 0 : -1; /* returns the bytes NOT read */
}

int semihost_write(int fd, const void *buf, size_t n)
{
    const unsigned args[3] = { (unsigned)fd, (unsigned)buf, (unsigned)n };
    return semihost_call(SYS_WRITE, args) == 0 ? 0 : -1;
}

void semihost_puts(const char *s)
{
    (void)semihost_call(SYS_WRITE0, s);
}

void semihost_exit(int code)
{
    const unsigned args[2] = { ADP_STOPPED_APPLICATION_EXIT, (unsigned)code };
    for (;;) {
        (void)semihost_call(SYS_EXIT_EXTENDED, args);
    }
}
