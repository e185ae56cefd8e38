/**
 * @file proto.h
 * @brief HIL protocol v3: one fixed 88-byte little-endian datagram.
 *
 *   offset size field
 *    0      4   magic "EHA3"
 *    4      2   version (3)
 *    6      2   type: OPEN 1, READ 2, WRITE 3, RESET 4, CLOSE 5, SAFE 6; a
 *               reply carries the request's type | 0x80
 *    8      8   token: the session's random token (0 in OPEN; the OPEN reply
 *               carries the new one; every other reply echoes the request's)
 *   16      4   status (replies): OK 0, BUSY 1, BAD_VALUE 2, NO_SESSION 3,
 *               EXPIRED 4 (the session timed out and the server applied its
 *               own safe command, in value), BAD_SEQ 5
 *   20      4   reserved, 0
 *   24      8   seq: OPEN a random nonce, READ/WRITE the client's sample
 *               index, SAFE/RESET/CLOSE the next command number; echoed
 *   32      8   sample: the plant's sample index of the reading (replies)
 *   40      8   value: double; OPEN/RESET the rest position (mm), WRITE and
 *               SAFE the command (V), replies the position (mm; SAFE's reply
 *               the command now held, V)
 *   48      8   time: double, the plant's time of the reading (s, replies)
 *   56     32   mac: HMAC-SHA-256 of bytes 0..55 under the shared key;
 *               zeros when the session has no key
 *
 * The threat it answers (docs/realtime.md, "HIL protocol v3"): a datagram with the
 * client's address and port forged by anyone who can send to the server.  A
 * session belongs to whoever holds its 64-bit token from the OS's random
 * source (sent only to the owner's address), not to an address and port;
 * commands (WRITE, SAFE, RESET, CLOSE) must carry a seq above the last one
 * applied and at most EHA_PROTO_SEQ_WINDOW above it, so a forged seq of 2^63
 * cannot mask the owner's commands.  With a shared key every datagram
 * carries its HMAC and anything else is dropped: a peer that reads the
 * traffic still cannot forge or alter a datagram, and replays fail the seq
 * and token checks.  Without a key, the token holds only against a sender
 * that cannot read the traffic (loopback, a private link).
 */
#ifndef EHA_RT_PROTO_H
#define EHA_RT_PROTO_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define EHA_PROTO_SIZE    88
#define EHA_PROTO_BODY    56 /**< bytes the MAC covers */
#define EHA_PROTO_MAC     32
#define EHA_PROTO_VERSION 3
#define EHA_PROTO_REPLY   0x80
/** Largest step of a command's seq over the last one applied. */
#define EHA_PROTO_SEQ_WINDOW 4096u

typedef enum {
    EHA_MSG_OPEN = 1,
    EHA_MSG_READ = 2,
    EHA_MSG_WRITE = 3,
    EHA_MSG_RESET = 4,
    EHA_MSG_CLOSE = 5,
    EHA_MSG_SAFE = 6
} eha_msg_type_t;

typedef enum {
    EHA_PST_OK = 0,
    EHA_PST_BUSY = 1,
    EHA_PST_BAD_VALUE = 2,
    EHA_PST_NO_SESSION = 3,
    EHA_PST_EXPIRED = 4,
    EHA_PST_BAD_SEQ = 5
} eha_proto_status_t;

typedef struct {
    uint16_t type;
    uint64_t token;
    uint32_t status;
    uint64_t seq, sample;
    double value, time;
} eha_msg_t;

/** Name of a reply status ("ok", "busy", ...; "unknown"). */
const char *eha_proto_status_name(uint32_t status);

/** Encode m into buf (EHA_PROTO_SIZE bytes), with its MAC under key
 *  (key_len 0: no key, the MAC field is zeros). */
void eha_proto_encode(const eha_msg_t *m, const unsigned char *key, size_t key_len,
                      unsigned char *buf);
/** Decode len bytes; 0 on success, -1 for a malformed datagram (size, magic,
 *  version, type, reserved bits, a non-finite value in a request), -2 when
 *  key_len > 0 and the MAC is not the key's. */
int eha_proto_decode(const unsigned char *buf, long len, const unsigned char *key, size_t key_len,
                     eha_msg_t *m);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_PROTO_H */
