/**
 * @file auth.h
 * @brief What the HIL protocol needs for its sessions: SHA-256 and
 *        HMAC-SHA-256 (FIPS 180-4, RFC 2104), and random bytes from the OS.
 *
 * The runtime has no dependencies, so the hash is here, in one compact file
 * (csrc/src/rt/auth.c), checked against the FIPS 180 and RFC 4231 test
 * vectors (csrc/tests/test_rt_hil.c) and against Python's hashlib/hmac
 * (tests/test_rt_session.py).  Keys longer than the block are hashed first,
 * as RFC 2104 says.  Nothing here allocates.
 */
#ifndef EHA_RT_AUTH_H
#define EHA_RT_AUTH_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EHA_SHA256_SIZE  32
#define EHA_SHA256_BLOCK 64
/** Shortest shared key a HIL session takes, bytes (128 bits). */
#define EHA_KEY_MIN 16
/** Longest shared key a HIL session takes, bytes (longer files are refused). */
#define EHA_KEY_MAX 256

typedef struct {
    uint32_t h[8];
    uint64_t bytes; /**< message length so far */
    unsigned char buf[EHA_SHA256_BLOCK];
    size_t fill;
} eha_sha256_t;

void eha_sha256_init(eha_sha256_t *s);
void eha_sha256_update(eha_sha256_t *s, const void *data, size_t len);
void eha_sha256_final(eha_sha256_t *s, unsigned char out[EHA_SHA256_SIZE]);
/** One-shot SHA-256 of len bytes. */
void eha_sha256(const void *data, size_t len, unsigned char out[EHA_SHA256_SIZE]);

/** HMAC-SHA-256 of msg under key (any length). */
void eha_hmac_sha256(const unsigned char *key, size_t key_len, const void *msg, size_t msg_len,
                     unsigned char out[EHA_SHA256_SIZE]);

/** Compare n bytes in time independent of where they differ; 1 when equal. */
int eha_auth_equal(const unsigned char *a, const unsigned char *b, size_t n);

/** Read a shared key file (`--key FILE` of ehatrack hil, ehatrack run and eharun): its
 *  bytes without one trailing newline (LF or CRLF), EHA_KEY_MIN..EHA_KEY_MAX of them, from a
 *  regular file only (file.h), read at most EHA_KEY_MAX + 2 bytes.  Returns 0; 1 when the key
 *  was read but others may read the file too (group or world permission bits: err holds the
 *  warning); -1 with the reason in err (one line that names the path). */
int eha_key_read(const char *path, unsigned char key[EHA_KEY_MAX], size_t *len, char *err,
                 size_t errn);

/** n random bytes from the OS (getrandom, else /dev/urandom); 0, or -1 when neither works. */
int eha_random_bytes(void *buf, size_t n);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_AUTH_H */
