/**
 * @file io_udp.h
 * @brief I/O driver: a HIL plant over UDP, protocol v3 (proto.h).
 *
 * open() sends OPEN with the rest position and a random nonce and waits for
 * the session's token (a few tries within open_timeout).  read(k) sends
 * READ(k) and waits for the reply of that very k until the deadline (replies
 * to earlier READs are dropped); a reading whose plant sample is not newer
 * than the last is STALE.  Every reply is checked: its token must be the
 * session's, its status OK, its time stamp finite and never behind the last
 * one, its sample index never behind the last; anything else is an I/O error
 * whose message says which (the loop latches it as an io fault).  write(k, u)
 * sends WRITE (seq k + 1) without waiting.  safe(u) sends SAFE and waits for
 * its acknowledgement, retrying every safe_retry seconds within
 * safe_timeout: EHA_IO_OK when the server acknowledged u, EHA_IO_HELD when
 * it answered that its own watchdog had ended the session and holds u,
 * EHA_IO_TIMEOUT when no acknowledgement came, EHA_IO_ERROR when it was
 * refused or another command is held.  close() sends CLOSE.  With a shared
 * key, every datagram is authenticated both ways (replies without the key's
 * MAC are dropped and counted), and an authenticated reply with another
 * session's token, which the server never sends, is a recorded one replayed:
 * dropped and counted, not a fault (without a key it is a fault: a server or a
 * spoofer that lies).
 */
#ifndef EHA_RT_IO_UDP_H
#define EHA_RT_IO_UDP_H

#include <stddef.h>
#include <stdint.h>

#include "eha/common.h"
#include "eha/rt/auth.h"
#include "eha/rt/io.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int fd;
    char host[64];
    int port;
    double open_timeout; /**< s */
    double safe_timeout; /**< s: the longest safe() waits for its acknowledgement */
    double safe_retry;   /**< s between SAFE tries */
    unsigned char key[EHA_KEY_MAX];
    size_t key_len;
    uint64_t token;       /**< the session's, from the OPEN reply */
    uint64_t last_sample; /**< plant sample of the last accepted reading */
    int have_sample;
    uint64_t cmd_seq;                 /**< seq of the last command sent */
    double plant_time;                /**< plant time of the last reply, s */
    uint64_t sent, received, dropped; /**< datagrams; dropped: not for us or late */
    uint64_t unauthenticated;         /**< replies whose MAC was not the key's */
    uint64_t replayed; /**< keyed replies of another session (recorded, replayed): dropped */
    int safe_tries;    /**< SAFE requests sent by the last safe() */
    double safe_held;  /**< the command the server said it holds, V */
    char err[320];
} eha_io_udp_t;

/** host: a numeric IPv4 address or a name; port 1..65535; open_timeout s > 0.
 *  EHA_ERR_VALUE for a bad address or port (see err).  No key; safe() waits
 *  at most 0.5 s, retrying every 20 ms. */
eha_status_t eha_io_udp_init(eha_io_udp_t *d, const char *host, int port, double open_timeout);
/** A shared key (0..EHA_KEY_MAX bytes; 0: none) and the safe acknowledgement's
 *  bounds: safe_timeout in (0, 10] s, safe_retry in (0, safe_timeout] s. */
eha_status_t eha_io_udp_configure(eha_io_udp_t *d, const unsigned char *key, size_t key_len,
                                  double safe_timeout, double safe_retry);
eha_io_t eha_io_udp_interface(eha_io_udp_t *d);
/** 1 when host names this machine only (every IPv4 address it resolves to is in 127.0.0.0/8):
 *  without a shared key, a session beyond loopback can be taken by whoever reads the traffic,
 *  and ehatrack run, ehatrack hil and eharun warn so. */
int eha_io_udp_loopback(const char *host);
size_t eha_sizeof_io_udp(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_IO_UDP_H */
