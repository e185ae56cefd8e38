/**
 * @file io_udp.h
 * @brief I/O driver: a HIL plant over UDP, protocol v2 (proto.h).
 *
 * open() sends OPEN with the rest position and waits for the session (a few
 * tries within open_timeout); read(k) sends READ(k) and waits for the reply
 * of that very k until the deadline (replies to earlier READs are dropped),
 * and a reading whose plant sample is not newer than the last is STALE;
 * write(k, u) sends WRITE(k, u) without waiting; safe(u) sends it twice
 * (the server applies one); close() sends CLOSE.
 */
#ifndef EHA_RT_IO_UDP_H
#define EHA_RT_IO_UDP_H

#include <stdint.h>

#include "eha/common.h"
#include "eha/rt/io.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    int fd;
    char host[64];
    int port;
    double open_timeout; /**< s */
    uint32_t session;
    uint64_t last_sample; /**< plant sample of the last accepted reading */
    int have_sample;
    uint64_t last_seq;                /**< seq of the last WRITE sent */
    double plant_time;                /**< plant time of the last reading, s */
    uint64_t sent, received, dropped; /**< datagrams; dropped: not for us or stale */
    char err[160];
} eha_io_udp_t;

/** host: a numeric IPv4 address or a name; port 1..65535; open_timeout s > 0.
 *  EHA_ERR_VALUE for a bad address or port (see err). */
eha_status_t eha_io_udp_init(eha_io_udp_t *d, const char *host, int port, double open_timeout);
eha_io_t eha_io_udp_interface(eha_io_udp_t *d);
size_t eha_sizeof_io_udp(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_IO_UDP_H */
