/**
 * @file semihost.h
 * @brief Arm semihosting (the debugger's or QEMU's host I/O) for the bare-metal test programs.
 *
 * Only what the emulated tests need: files on the host (open, read, write, close, length),
 * text on the host's stdout and the exit status.  Each call is a `bkpt 0xAB` that the host
 * services; on a board without a debugger attached it halts the core, so firmware that ships
 * does not link this file.
 */
#ifndef EHA_TARGET_SEMIHOST_H
#define EHA_TARGET_SEMIHOST_H

#include <stddef.h>

/** Open a host file, mode "rb" or "wb"; a handle >= 0, or -1. */
int semihost_open(const char *path, const char *mode);
int semihost_close(int fd);
/** Bytes of an open file, or -1. */
long semihost_flen(int fd);
/** Read / write n bytes; 0 when all were transferred, -1 otherwise. */
int semihost_read(int fd, void *buf, size_t n);
int semihost_write(int fd, const void *buf, size_t n);
/** Write a NUL-terminated string to the host's stdout. */
void semihost_puts(const char *s);
/** End the emulation with exit status `code` (SYS_EXIT_EXTENDED). */
void semihost_exit(int code) __attribute__((noreturn));

#endif
