/* HIL protocol v3 datagrams, little-endian on every host, with an optional HMAC. */
#include "eha/rt/proto.h"

#include <math.h>
#include <string.h>

#include "eha/rt/auth.h"

static const char *const STATUS_NAMES[] = { "ok",         "busy",    "bad value",
                                            "no session", "expired", "bad seq" };

const char *eha_proto_status_name(uint32_t status)
{
    return status <= EHA_PST_BAD_SEQ ? STATUS_NAMES[status] : "unknown";
}

static void put_u16(unsigned char *b, uint16_t v)
{
    b[0] = (unsigned char)(v & 0xffu);
    b[1] = (unsigned char)(v >> 8);
}

static void put_u32(unsigned char *b, uint32_t v)
{
    for (int i = 0; i < 4; ++i) {
        b[i] = (unsigned char)((v >> (8 * i)) & 0xffu);
    }
}

static void put_u64(unsigned char *b, uint64_t v)
{
    for (int i = 0; i < 8; ++i) {
        b[i] = (unsigned char)((v >> (8 * i)) & 0xffu);
    }
}

static void put_f64(unsigned char *b, double x)
{
    uint64_t v;
    memcpy(&v, &x, sizeof(v));
    put_u64(b, v);
}

static uint16_t get_u16(const unsigned char *b)
{
    return (uint16_t)(b[0] | (b[1] << 8));
}

static uint32_t get_u32(const unsigned char *b)
{
    uint32_t v = 0;
    for (int i = 3; i >= 0; --i) {
        v = (v << 8) | b[i];
    }
    return v;
}

static uint64_t get_u64(const unsigned char *b)
{
    uint64_t v = 0;
    for (int i = 7; i >= 0; --i) {
        v = (v << 8) | b[i];
    }
    return v;
}

static double get_f64(const unsigned char *b)
{
    const uint64_t v = get_u64(b);
    double x;
    memcpy(&x, &v, sizeof(x));
    return x;
}

void eha_proto_encode(const eha_msg_t *m, const unsigned char *key, size_t key_len,
                      unsigned char *buf)
{
    memcpy(buf, "EHA3", 4);
    put_u16(buf + 4, EHA_PROTO_VERSION);
    put_u16(buf + 6, m->type);
    put_u64(buf + 8, m->token);
    put_u32(buf + 16, m->status);
    put_u32(buf + 20, 0);
    put_u64(buf + 24, m->seq);
    put_u64(buf + 32, m->sample);
    put_f64(buf + 40, m->value);
    put_f64(buf + 48, m->time);
    if (key_len > 0) {
        eha_hmac_sha256(key, key_len, buf, EHA_PROTO_BODY, buf + EHA_PROTO_BODY);
    } else {
        memset(buf + EHA_PROTO_BODY, 0, EHA_PROTO_MAC);
    }
}

int eha_proto_decode(const unsigned char *buf, long len, const unsigned char *key, size_t key_len,
                     eha_msg_t *m)
{
    if (len != EHA_PROTO_SIZE || memcmp(buf, "EHA3", 4) != 0 ||
        get_u16(buf + 4) != EHA_PROTO_VERSION || get_u32(buf + 20) != 0) {
        return -1;
    }
    if (key_len > 0) {
        unsigned char mac[EHA_SHA256_SIZE];
        eha_hmac_sha256(key, key_len, buf, EHA_PROTO_BODY, mac);
        if (!eha_auth_equal(mac, buf + EHA_PROTO_BODY, EHA_PROTO_MAC)) {
            return -2;
        }
    }
    m->type = get_u16(buf + 6);
    const unsigned base = m->type & ~(unsigned)EHA_PROTO_REPLY;
    if (base < EHA_MSG_OPEN || base > EHA_MSG_SAFE || (m->type & 0x7f00u)) {
        return -1;
    }
    m->token = get_u64(buf + 8);
    m->status = get_u32(buf + 16);
    m->seq = get_u64(buf + 24);
    m->sample = get_u64(buf + 32);
    m->value = get_f64(buf + 40);
    m->time = get_f64(buf + 48);
    /* A reply refusing a request may carry NaN; a request never may. */
    if (!(m->type & EHA_PROTO_REPLY) && (!isfinite(m->value) || !isfinite(m->time))) {
        return -1;
    }
    return 0;
}
