/**
 * @file file.h
 * @brief Files a user names: read only regular ones, write only regular ones.
 *
 * Reading: a FIFO would block the open, /dev/zero would never end, a tty has
 * effects of its own.  eha_rt_open_regular() checks the path with stat before
 * it opens it, opens it with O_NONBLOCK | O_NOCTTY (a FIFO swapped in between
 * cannot block) and checks the open descriptor again: what is read is a
 * regular file.  The same rule as Python's ehatrack.readfile, for the C
 * programs (eharun's configuration, reference and key).
 *
 * Writing: an output folder another user can write to may hold a planted
 * symbolic link (the log would overwrite its target, as root any file) or a
 * FIFO (the open would block the run before its first sample).
 * eha_rt_create_regular() never follows a link (O_NOFOLLOW), never blocks
 * (O_NONBLOCK), and truncates only what fstat says is a regular file.
 */
#ifndef EHA_RT_FILE_H
#define EHA_RT_FILE_H

#include <stddef.h>

#ifdef __cplusplus
extern "C" {
#endif

/** What a file of mode m is, for messages ("a named pipe (FIFO)", "a folder", ...). */
const char *eha_rt_file_kind(unsigned mode);

/** Open path for reading if it is a regular file (links followed); the descriptor, or -1
 *  with one line in err: "PATH: is a named pipe (FIFO), not a WHAT file", "no such WHAT
 *  file: PATH", "cannot read the WHAT file PATH: reason". */
int eha_rt_open_regular(const char *path, const char *what, char *err, size_t errn);

/** Create or truncate path for writing, never through a symbolic link and only if it is (or
 *  becomes) a regular file; the descriptor (O_CLOEXEC, blocking writes), or -1 with one line
 *  in err ("PATH: is a symbolic link, not written through", "PATH: is a named pipe (FIFO),
 *  not a WHAT file", "cannot write the WHAT file PATH: reason"). */
int eha_rt_create_regular(const char *path, const char *what, char *err, size_t errn);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_FILE_H */
