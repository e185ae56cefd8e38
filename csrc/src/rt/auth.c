/* SHA-256 (FIPS 180-4), HMAC-SHA-256 (RFC 2104) and random bytes from the OS. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/auth.h"

#include <errno.h>
#include <fcntl.h>
#include <stdio.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>
#if defined(__linux__) && defined(__GLIBC__) && (__GLIBC__ > 2 || __GLIBC_MINOR__ >= 25)
#include <sys/random.h>
#define EHA_HAVE_GETRANDOM 1
#endif

#include "eha/rt/file.h"

static const uint32_t K[64] = {
    0x428a2f98u, 0x71374491u, 0xb5c0fbcfu, 0xe9b5dba5u, 0x3956c25bu, 0x59f111f1u, 0x923f82a4u,
    0xab1c5ed5u, 0xd807aa98u, 0x12835b01u, 0x243185beu, 0x550c7dc3u, 0x72be5d74u, 0x80deb1feu,
    0x9bdc06a7u, 0xc19bf174u, 0xe49b69c1u, 0xefbe4786u, 0x0fc19dc6u, 0x240ca1ccu, 0x2de92c6fu,
    0x4a7484aau, 0x5cb0a9dcu, 0x76f988dau, 0x983e5152u, 0xa831c66du, 0xb00327c8u, 0xbf597fc7u,
    0xc6e00bf3u, 0xd5a79147u, 0x06ca6351u, 0x14292967u, 0x27b70a85u, 0x2e1b2138u, 0x4d2c6dfcu,
    0x53380d13u, 0x650a7354u, 0x766a0abbu, 0x81c2c92eu, 0x92722c85u, 0xa2bfe8a1u, 0xa81a664bu,
    0xc24b8b70u, 0xc76c51a3u, 0xd192e819u, 0xd6990624u, 0xf40e3585u, 0x106aa070u, 0x19a4c116u,
    0x1e376c08u, 0x2748774cu, 0x34b0bcb5u, 0x391c0cb3u, 0x4ed8aa4au, 0x5b9cca4fu, 0x682e6ff3u,
    0x748f82eeu, 0x78a5636fu, 0x84c87814u, 0x8cc70208u, 0x90befffau, 0xa4506cebu, 0xbef9a3f7u,
    0xc67178f2u
};

static uint32_t ror(uint32_t x, unsigned n)
{
    return (x >> n) | (x << (32u - n));
}

static void compress(uint32_t h[8], const unsigned char *p)
{
    uint32_t w[64];
    for (int i = 0; i < 16; ++i) {
        w[i] = (uint32_t)p[4 * i] << 24 | (uint32_t)p[4 * i + 1] << 16 |
               (uint32_t)p[4 * i + 2] << 8 | (uint32_t)p[4 * i + 3];
    }
    for (int i = 16; i < 64; ++i) {
        const uint32_t s0 = ror(w[i - 15], 7) ^ ror(w[i - 15], 18) ^ (w[i - 15] >> 3);
        const uint32_t s1 = ror(w[i - 2], 17) ^ ror(w[i - 2], 19) ^ (w[i - 2] >> 10);
        w[i] = w[i - 16] + s0 + w[i - 7] + s1;
    }
    uint32_t a = h[0], b = h[1], c = h[2], d = h[3], e = h[4], f = h[5], g = h[6], hh = h[7];
    for (int i = 0; i < 64; ++i) {
        const uint32_t t1 =
            hh + (ror(e, 6) ^ ror(e, 11) ^ ror(e, 25)) + ((e & f) ^ (~e & g)) + K[i] + w[i];
        const uint32_t t2 = (ror(a, 2) ^ ror(a, 13) ^ ror(a, 22)) + ((a & b) ^ (a & c) ^ (b & c));
        hh = g;
        g = f;
        f = e;
        e = d + t1;
        d = c;
        c = b;
        b = a;
        a = t1 + t2;
    }
    h[0] += a;
    h[1] += b;
    h[2] += c;
    h[3] += d;
    h[4] += e;
    h[5] += f;
    h[6] += g;
    h[7] += hh;
}

void eha_sha256_init(eha_sha256_t *s)
{
    static const uint32_t H0[8] = { 0x6a09e667u, 0xbb67ae85u, 0x3c6ef372u, 0xa54ff53au,
                                    0x510e527fu, 0x9b05688cu, 0x1f83d9abu, 0x5be0cd19u };
    memcpy(s->h, H0, sizeof(H0));
    s->bytes = 0;
    s->fill = 0;
}

void eha_sha256_update(eha_sha256_t *s, const void *data, size_t len)
{
    const unsigned char *p = data;
    s->bytes += len;
    while (len > 0) {
        const size_t take = len < EHA_SHA256_BLOCK - s->fill ? len : EHA_SHA256_BLOCK - s->fill;
        memcpy(s->buf + s->fill, p, take);
        s->fill += take;
        p += take;
        len -= take;
        if (s->fill == EHA_SHA256_BLOCK) {
            compress(s->h, s->buf);
            s->fill = 0;
        }
    }
}

void eha_sha256_final(eha_sha256_t *s, unsigned char out[EHA_SHA256_SIZE])
{
    const uint64_t bits = s->bytes * 8u;
    const unsigned char one = 0x80, zero = 0;
    eha_sha256_update(s, &one, 1);
    while (s->fill != EHA_SHA256_BLOCK - 8) {
        eha_sha256_update(s, &zero, 1);
    }
    unsigned char len[8];
    for (int i = 0; i < 8; ++i) {
        len[i] = (unsigned char)(bits >> (56 - 8 * i));
    }
    eha_sha256_update(s, len, 8);
    for (int i = 0; i < 8; ++i) {
        out[4 * i] = (unsigned char)(s->h[i] >> 24);
        out[4 * i + 1] = (unsigned char)(s->h[i] >> 16);
        out[4 * i + 2] = (unsigned char)(s->h[i] >> 8);
        out[4 * i + 3] = (unsigned char)s->h[i];
    }
}

void eha_sha256(const void *data, size_t len, unsigned char out[EHA_SHA256_SIZE])
{
    eha_sha256_t s;
    eha_sha256_init(&s);
    eha_sha256_update(&s, data, len);
    eha_sha256_final(&s, out);
}

void eha_hmac_sha256(const unsigned char *key, size_t key_len, const void *msg, size_t msg_len,
                     unsigned char out[EHA_SHA256_SIZE])
{
    unsigned char k0[EHA_SHA256_BLOCK], pad[EHA_SHA256_BLOCK], inner[EHA_SHA256_SIZE];
    memset(k0, 0, sizeof(k0));
    if (key_len > EHA_SHA256_BLOCK) {
        eha_sha256(key, key_len, k0);
    } else if (key_len > 0) {
        memcpy(k0, key, key_len);
    }
    eha_sha256_t s;
    for (int i = 0; i < EHA_SHA256_BLOCK; ++i) {
        pad[i] = (unsigned char)(k0[i] ^ 0x36u);
    }
    eha_sha256_init(&s);
    eha_sha256_update(&s, pad, sizeof(pad));
    eha_sha256_update(&s, msg, msg_len);
    eha_sha256_final(&s, inner);
    for (int i = 0; i < EHA_SHA256_BLOCK; ++i) {
        pad[i] = (unsigned char)(k0[i] ^ 0x5cu);
    }
    eha_sha256_init(&s);
    eha_sha256_update(&s, pad, sizeof(pad));
    eha_sha256_update(&s, inner, sizeof(inner));
    eha_sha256_final(&s, out);
}

int eha_auth_equal(const unsigned char *a, const unsigned char *b, size_t n)
{
    unsigned char d = 0;
    for (size_t i = 0; i < n; ++i) {
        d |= (unsigned char)(a[i] ^ b[i]);
    }
    return d == 0;
}

int eha_random_bytes(void *buf, size_t n)
{
    unsigned char *p = buf;
    size_t got = 0;
#ifdef EHA_HAVE_GETRANDOM
    while (got < n) {
        const ssize_t r = getrandom(p + got, n - got, 0);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            break; /* an old kernel: fall back to the device */
        }
        got += (size_t)r;
    }
    if (got == n) {
        return 0;
    }
#endif
    const int fd = open("/dev/urandom", O_RDONLY);
    if (fd < 0) {
        return -1;
    }
    while (got < n) {
        const ssize_t r = read(fd, p + got, n - got);
        if (r <= 0) {
            if (r < 0 && errno == EINTR) {
                continue;
            }
            close(fd);
            return -1;
        }
        got += (size_t)r;
    }
    close(fd);
    return 0;
}

int eha_key_read(const char *path, unsigned char key[EHA_KEY_MAX], size_t *len, char *err,
                 size_t errn)
{
    char tmp[8];
    if (!err || !errn) {
        err = tmp;
        errn = sizeof(tmp);
    }
    *len = 0;
    const int fd = eha_rt_open_regular(path, "key", err, errn);
    if (fd < 0) {
        return -1;
    }
    unsigned char buf[EHA_KEY_MAX + 3]; /* the key, a CRLF, and one byte that says "too long" */
    size_t n = 0;
    while (n < sizeof(buf)) {
        const ssize_t r = read(fd, buf + n, sizeof(buf) - n);
        if (r < 0 && errno == EINTR) {
            continue;
        }
        if (r < 0) {
            snprintf(err, errn, "cannot read the key file %s: %s", path, strerror(errno));
            close(fd);
            return -1;
        }
        if (r == 0) {
            break;
        }
        n += (size_t)r;
    }
    struct stat st;
    const int shared = fstat(fd, &st) == 0 && (st.st_mode & (S_IRWXG | S_IRWXO));
    close(fd);
    if (n == sizeof(buf)) {
        snprintf(err, errn, "%s: larger than %d bytes: not a key file", path, EHA_KEY_MAX + 2);
        return -1;
    }
    if (n > 0 && buf[n - 1] == '\n') {
        n -= 1 + (n > 1 && buf[n - 2] == '\r');
    }
    if (n < EHA_KEY_MIN || n > EHA_KEY_MAX) {
        snprintf(err, errn,
                 "%s: a key of %u bytes; give %d to %d random bytes (e.g. `head -c 32 "
                 "/dev/urandom | base64 > hil.key`)",
                 path, (unsigned)n, EHA_KEY_MIN, EHA_KEY_MAX);
        return -1;
    }
    memcpy(key, buf, n);
    *len = n;
    memset(buf, 0, sizeof(buf));
    if (shared) {
        snprintf(err, errn,
                 "%s: other users may read it (mode %03o): whoever reads the key can forge "
                 "every datagram (chmod 600 it)",
                 path, (unsigned)(st.st_mode & 0777));
        return 1;
    }
    err[0] = '\0';
    return 0;
}
