/**
 * @file hil.h
 * @brief The hardware-in-the-loop server: a plant behind UDP, protocol v2.
 *
 * Free-running (the default): the plant advances on its own
 * CLOCK_MONOTONIC clock in sub-steps of substep seconds (absolute
 * deadlines), holds the last command it received (zero-order hold, applied
 * from the next sub-step), and samples its sensor every sub sub-steps; a READ
 * is answered at once with the latest sample and its time stamp, so a late,
 * lost or jittery controller has its physical effect.  The sample clock
 * starts when a session opens.
 *
 * Lock-step: the plant advances one sample per WRITE, exactly the batch
 * runner's sequence (for bit-exact checks).
 *
 * Sessions: one owner (address and port).  Another client gets BUSY until
 * the owner closes or stays silent for owner_timeout.  OPEN/RESET positions
 * must be finite and within [0, stroke] (BAD_VALUE otherwise).  Malformed
 * datagrams are counted and dropped; nothing a client sends stops the server.
 */
#ifndef EHA_RT_HIL_H
#define EHA_RT_HIL_H

#include <stdint.h>

#include "eha/common.h"
#include "eha/plant/plant.h"
#include "eha/rt/clock.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint64_t requests, malformed, refused, duplicates, resets, sessions;
    uint64_t samples, substeps, overruns;
    double lateness_max_us;
} eha_hil_stats_t;

typedef struct {
    int fd;
    char host[64];
    int port; /**< the bound port (after init with port 0) */
    eha_plant_t plant;
    void (*reset)(void *self, double y0);
    double substep;       /**< s per plant step */
    int sub;              /**< plant steps per sensor sample */
    double stroke;        /**< mm */
    double owner_timeout; /**< s */
    int lockstep;
    int priority;
    /* session */
    int owned;
    unsigned char owner_addr[128]; /**< struct sockaddr_storage bytes */
    uint32_t owner_len;
    uint32_t session, next_session;
    int64_t last_heard_ns;
    int have_write;
    uint64_t last_write;
    double u_held, u_next;
    int64_t t0_ns; /**< start of the sample clock */
    uint64_t tick; /**< sub-steps done since t0 */
    uint64_t sample;
    double y_sample;
    int stop; /**< atomic */
    eha_rt_sched_t sched;
    eha_hil_stats_t stats;
    char err[160];
} eha_hil_t;

/** Bind host:port (port 0 picks one, see h->port).  plant steps substep
 *  seconds; reset puts it at rest at a position (mm).  EHA_ERR_VALUE with a
 *  message in h->err when the address cannot be bound. */
eha_status_t eha_hil_init(eha_hil_t *h, const char *host, int port, eha_plant_t plant,
                          void (*reset)(void *self, double y0), double substep, int sub,
                          double stroke, int lockstep);
/** Serve until eha_hil_request_stop(); returns 0, or -1 on a socket error. */
int eha_hil_serve(eha_hil_t *h);
void eha_hil_request_stop(eha_hil_t *h);
void eha_hil_close(eha_hil_t *h);
/** How long a silent owner keeps its session (s, > 0) and the server's
 *  SCHED_FIFO priority (0: normal scheduling); call before serve. */
void eha_hil_configure(eha_hil_t *h, double owner_timeout, int priority);
int eha_hil_port(const eha_hil_t *h);
const eha_hil_stats_t *eha_hil_stats(const eha_hil_t *h);
const char *eha_hil_error(const eha_hil_t *h);
/** The plant's present sample index and its time, s (for status lines). */
uint64_t eha_hil_sample(const eha_hil_t *h);
/** The last command received, V (what the valve holds). */
double eha_hil_command(const eha_hil_t *h);
size_t eha_sizeof_hil(void);
size_t eha_sizeof_hil_stats(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_HIL_H */
