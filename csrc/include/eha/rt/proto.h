/**
 * @file proto.h
 * @brief HIL protocol v2: one fixed 48-byte little-endian datagram.
 *
 *   offset size field
 *    0      4   magic "EHA2"
 *    4      2   version (2)
 *    6      2   type: OPEN 1, READ 2, WRITE 3, RESET 4, CLOSE 5; a reply
 *               carries the request's type | 0x80
 *    8      4   session id (given by the OPEN reply; 0 in OPEN)
 *   12      4   status (replies): OK 0, BUSY 1, BAD_VALUE 2, NO_SESSION 3
 *   16      8   seq: the client's sample index, echoed in the reply
 *   24      8   sample: the plant's sample index of the reading (replies)
 *   32      8   value: double; OPEN/RESET the rest position (mm), WRITE the
 *               command (V), replies the position (mm)
 *   40      8   time: double, the plant's time of the reading (s, replies)
 *
 * A session belongs to the client (address and port) that opened it; others
 * get BUSY.  WRITEs with a seq not above the last one applied are dropped
 * (a duplicate never steps the plant twice).  A datagram of another size,
 * magic or version, of an unknown type or with a non-finite value is
 * counted and dropped.  Every request but WRITE is answered.
 */
#ifndef EHA_RT_PROTO_H
#define EHA_RT_PROTO_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EHA_PROTO_SIZE    48
#define EHA_PROTO_VERSION 2
#define EHA_PROTO_REPLY   0x80

typedef enum {
    EHA_MSG_OPEN = 1,
    EHA_MSG_READ = 2,
    EHA_MSG_WRITE = 3,
    EHA_MSG_RESET = 4,
    EHA_MSG_CLOSE = 5
} eha_msg_type_t;

typedef enum {
    EHA_PST_OK = 0,
    EHA_PST_BUSY = 1,
    EHA_PST_BAD_VALUE = 2,
    EHA_PST_NO_SESSION = 3
} eha_proto_status_t;

typedef struct {
    uint16_t type;
    uint32_t session, status;
    uint64_t seq, sample;
    double value, time;
} eha_msg_t;

/** Encode m into buf (EHA_PROTO_SIZE bytes). */
void eha_proto_encode(const eha_msg_t *m, unsigned char *buf);
/** Decode len bytes; 0 on success, -1 for a malformed datagram (size, magic,
 *  version, type or a non-finite value). */
int eha_proto_decode(const unsigned char *buf, long len, eha_msg_t *m);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_PROTO_H */
