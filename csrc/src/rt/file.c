/* Files a user names: only regular ones are read or written. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/file.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#ifndef O_NOFOLLOW
#define O_NOFOLLOW 0
#endif
#ifndef O_CLOEXEC
#define O_CLOEXEC 0
#endif

const char *eha_rt_file_kind(unsigned mode)
{
    const mode_t m = (mode_t)mode;
    return S_ISDIR(m)    ? "a folder"
           : S_ISFIFO(m) ? "a named pipe (FIFO)"
           : S_ISCHR(m)  ? "a character device"
           : S_ISBLK(m)  ? "a block device"
           : S_ISSOCK(m) ? "a socket"
           : S_ISLNK(m)  ? "a symbolic link"
           : S_ISREG(m)  ? "a regular file"
                         : "a special file";
}

static void say(char *err, size_t errn, const char *path, const char *what, int e, int reading)
{
    if (!err || !errn) {
        return;
    }
    if (reading && (e == ENOENT || e == ENOTDIR)) {
        snprintf(err, errn, "no such %s file: %s", what, path);
    } else {
        snprintf(err, errn, "cannot %s the %s file %s: %s", reading ? "read" : "write", what, path,
                 strerror(e));
    }
}

static void not_regular(char *err, size_t errn, const char *path, const char *what, mode_t m)
{
    if (err && errn) {
        snprintf(err, errn, "%s: is %s, not a %s file", path, eha_rt_file_kind((unsigned)m), what);
    }
}

int eha_rt_open_regular(const char *path, const char *what, char *err, size_t errn)
{
    struct stat st;
    if (stat(path, &st) != 0) {
        say(err, errn, path, what, errno, 1);
        return -1;
    }
    if (!S_ISREG(st.st_mode)) {
        not_regular(err, errn, path, what, st.st_mode);
        return -1;
    }
    const int fd = open(path, O_RDONLY | O_NONBLOCK | O_NOCTTY | O_CLOEXEC);
    if (fd < 0) {
        say(err, errn, path, what, errno, 1);
        return -1;
    }
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) { /* replaced since the stat above */
        not_regular(err, errn, path, what, st.st_mode);
        close(fd);
        return -1;
    }
    return fd;
}

int eha_rt_create_regular(const char *path, const char *what, char *err, size_t errn)
{
    struct stat st;
    if (lstat(path, &st) == 0) {
        if (S_ISLNK(st.st_mode)) {
            if (err && errn) {
                snprintf(err, errn, "%s: is a symbolic link, not written through (remove it)",
                         path);
            }
            return -1;
        }
        if (!S_ISREG(st.st_mode)) {
            not_regular(err, errn, path, what, st.st_mode);
            return -1;
        }
    }
    const int fd =
        open(path, O_WRONLY | O_CREAT | O_NOFOLLOW | O_NONBLOCK | O_NOCTTY | O_CLOEXEC, 0644);
    if (fd < 0) {
        say(err, errn, path, what, errno, 0);
        return -1;
    }
    if (fstat(fd, &st) != 0 || !S_ISREG(st.st_mode)) { /* replaced since the lstat above */
        not_regular(err, errn, path, what, st.st_mode);
        close(fd);
        return -1;
    }
    const int flags = fcntl(fd, F_GETFL);
    if (ftruncate(fd, 0) != 0 || flags < 0 || fcntl(fd, F_SETFL, flags & ~O_NONBLOCK) != 0) {
        say(err, errn, path, what, errno, 0);
        close(fd);
        return -1;
    }
    return fd;
}
