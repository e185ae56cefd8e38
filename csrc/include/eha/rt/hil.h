/**
 * @file hil.h
 * @brief The hardware-in-the-loop server: a plant behind UDP, protocol v3.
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
 * Sessions (proto.h): one owner, who holds the session's random token and
 * sends from the address and port that opened it.  Another client gets BUSY
 * until the owner closes or goes silent; a datagram from the owner's address
 * without its token (a forged one) is counted and dropped unanswered, as is
 * one whose MAC is not the shared key's.  Commands carry a seq within the
 * window above the last one applied.  Only a fresh datagram of the owner keeps
 * its session alive: a command within the window, or a READ whose seq is above
 * every READ before it; a recorded datagram replayed (which a shared key does
 * not stop) is answered or dropped as before but never holds the session, so
 * it cannot defeat the watchdog below.  An OPEN whose reply was lost may be
 * sent again (same nonce, same address): it gets the same reply.  An OPEN
 * nonce that opened one of the last EHA_HIL_NONCES sessions is a replay and is
 * dropped unanswered (counted).  OPEN/RESET positions must be finite and
 * within [0, stroke] (BAD_VALUE otherwise).  Malformed datagrams are counted
 * and dropped; nothing a client sends stops the server.
 *
 * Like a valve amplifier with its own watchdog, the server nulls the valve
 * itself: when the owner stays silent for owner_timeout, or closes, the plant
 * gets safe_command (not the last command), the session ends, and a silent
 * owner's timeout is counted (stats.owner_timeouts, with its time).  A
 * request carrying the token of a session that timed out is answered EXPIRED
 * with the command the server applied, so a client that stalled learns what
 * the valve holds.  A SAFE request is applied at once and acknowledged with
 * the command now held: the client's confirmation of its safe state.
 */
#ifndef EHA_RT_HIL_H
#define EHA_RT_HIL_H

#include <stdint.h>

#include "eha/common.h"
#include "eha/plant/plant.h"
#include "eha/rt/auth.h"
#include "eha/rt/clock.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    uint64_t requests, malformed, refused, duplicates, resets, sessions;
    uint64_t samples, substeps, overruns;
    uint64_t forged;          /**< from the owner's address without its token */
    uint64_t unauthenticated; /**< MAC not the shared key's (or none) */
    uint64_t bad_seq;         /**< commands beyond the seq window */
    uint64_t owner_timeouts;  /**< silent owners whose valve the server nulled */
    uint64_t safe_acks;       /**< SAFE requests applied and acknowledged */
    uint64_t replayed;        /**< OPENs with a used nonce, READs not newer than the last */
    double lateness_max_us;
    double last_timeout_s; /**< session time of the last owner timeout, s */
} eha_hil_stats_t;

/** OPEN nonces the server remembers (a replayed OPEN of one of these sessions is dropped). */
#define EHA_HIL_NONCES 256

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
    double safe_command; /**< V: what the server applies when a session ends */
    unsigned char key[EHA_KEY_MAX];
    size_t key_len; /**< 0: no shared key */
    /* session */
    int owned;
    unsigned char owner_addr[128]; /**< struct sockaddr_storage bytes */
    uint32_t owner_len;
    uint64_t token;      /**< the owner's random token */
    uint64_t cmd_seq;    /**< seq of the last command applied */
    uint64_t open_nonce; /**< the nonce of the OPEN that started the session */
    uint64_t read_seq;   /**< seq of the newest READ of the session */
    int have_read;
    uint64_t nonces[EHA_HIL_NONCES]; /**< nonces of recent OPENs (a ring) */
    unsigned nonce_next;
    int64_t last_heard_ns; /**< the owner's last fresh datagram */
    int expired;           /**< the last session timed out: its token gets EXPIRED */
    uint64_t expired_token;
    unsigned char expired_addr[128];
    uint32_t expired_len;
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
/** Serve until eha_hil_request_stop(); returns 0, or -1 on a socket error.  While it serves
 *  it holds the CPU-latency request (/dev/cpu_dma_latency at 0 us, where permitted), as the
 *  loop does: the plant's sub-steps wake on time. */
int eha_hil_serve(eha_hil_t *h);
void eha_hil_request_stop(eha_hil_t *h);
void eha_hil_close(eha_hil_t *h);
/** How long a silent owner keeps its session (s, > 0), the server's
 *  SCHED_FIFO priority (0: normal scheduling) and the command it applies when
 *  a session ends (V, finite); call before serve.  EHA_ERR_VALUE (message in
 *  err) for a timeout or command out of range. */
eha_status_t eha_hil_configure(eha_hil_t *h, double owner_timeout, int priority,
                               double safe_command);
/** The shared key every datagram must be authenticated with (1..EHA_KEY_MAX
 *  bytes; len 0 removes it); call before serve. */
eha_status_t eha_hil_set_key(eha_hil_t *h, const unsigned char *key, size_t len);
int eha_hil_port(const eha_hil_t *h);
const eha_hil_stats_t *eha_hil_stats(const eha_hil_t *h);
/** What the server's scheduling request obtained (valid once serve has started). */
const eha_rt_sched_t *eha_hil_sched(const eha_hil_t *h);
const char *eha_hil_error(const eha_hil_t *h);
/** The plant's present sample index and its time, s (for status lines). */
uint64_t eha_hil_sample(const eha_hil_t *h);
/** The command the valve holds now, V (the last one received, or the
 *  server's safe command after a session ended). */
double eha_hil_command(const eha_hil_t *h);
size_t eha_sizeof_hil(void);
size_t eha_sizeof_hil_stats(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_HIL_H */
