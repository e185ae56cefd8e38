/* HIL protocol v2 datagrams, little-endian on every host. */
#include "eha/rt/proto.h"

#include <math.h>
#include <string.h>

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

void eha_proto_encode(const eha_msg_t *m, unsigned char *buf)
{
    memcpy(buf, "EHA2", 4);
    put_u16(buf + 4, EHA_PROTO_VERSION);
    put_u16(buf + 6, m->type);
    put_u32(buf + 8, m->session);
    put_u32(buf + 12, m->status);
    put_u64(buf + 16, m->seq);
    put_u64(buf + 24, m->sample);
    put_f64(buf + 32, m->value);
    put_f64(buf + 40, m->time);
}

int eha_proto_decode(const unsigned char *buf, long len, eha_msg_t *m)
{
    if (len != EHA_PROTO_SIZE || memcmp(buf, "EHA2", 4) != 0 ||
        get_u16(buf + 4) != EHA_PROTO_VERSION) {
        return -1;
    }
    m->type = get_u16(buf + 6);
    const unsigned base = m->type & ~(unsigned)EHA_PROTO_REPLY;
    if (base < EHA_MSG_OPEN || base > EHA_MSG_CLOSE || (m->type & 0x7f00u)) {
        return -1;
    }
    m->session = get_u32(buf + 8);
    m->status = get_u32(buf + 12);
    m->seq = get_u64(buf + 16);
    m->sample = get_u64(buf + 24);
    m->value = get_f64(buf + 32);
    m->time = get_f64(buf + 40);
    /* A reply refusing a request may carry NaN; a request never may. */
    if (!(m->type & EHA_PROTO_REPLY) && (!isfinite(m->value) || !isfinite(m->time))) {
        return -1;
    }
    return 0;
}
