/* The HIL server: a plant behind UDP (protocol v3), free-running or lock-step, with its own
 * watchdog that nulls the valve of a silent owner. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/hil.h"

#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <unistd.h>

#include "eha/rt/proto.h"

#define LOAD(p)     __atomic_load_n((p), __ATOMIC_ACQUIRE)
#define STORE(p, v) __atomic_store_n((p), (v), __ATOMIC_RELEASE)

eha_status_t eha_hil_init(eha_hil_t *h, const char *host, int port, eha_plant_t plant,
                          void (*reset)(void *self, double y0), double substep, int sub,
                          double stroke, int lockstep)
{
    if (!h || !host || !plant.measure || !plant.step || !reset) {
        return EHA_ERR_ARG;
    }
    memset(h, 0, sizeof(*h));
    h->fd = -1;
    if (port < 0 || port > 65535) {
        snprintf(h->err, sizeof(h->err), "port %d out of range 0..65535", port);
        return EHA_ERR_VALUE;
    }
    if (!(substep > 0.0) || !isfinite(substep) || sub < 1 || !(stroke > 0.0) || !isfinite(stroke) ||
        strlen(host) >= sizeof(h->host)) {
        snprintf(h->err, sizeof(h->err), "invalid HIL settings");
        return EHA_ERR_VALUE;
    }
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof(hints));
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    hints.ai_flags = AI_PASSIVE;
    char ps[16];
    snprintf(ps, sizeof(ps), "%d", port);
    const int gai = getaddrinfo(host, ps, &hints, &res);
    if (gai != 0 || !res) {
        snprintf(h->err, sizeof(h->err), "cannot listen on %s:%d: %s", host, port,
                 gai_strerror(gai));
        return EHA_ERR_VALUE;
    }
    h->fd = socket(res->ai_family, res->ai_socktype, res->ai_protocol);
    if (h->fd < 0 || bind(h->fd, res->ai_addr, res->ai_addrlen) != 0) {
        snprintf(h->err, sizeof(h->err), "cannot listen on %s:%d: %s", host, port, strerror(errno));
        if (h->fd >= 0) {
            close(h->fd);
        }
        h->fd = -1;
        freeaddrinfo(res);
        return EHA_ERR_VALUE;
    }
    freeaddrinfo(res);
    struct sockaddr_in sin;
    socklen_t sl = sizeof(sin);
    h->port = port;
    if (getsockname(h->fd, (struct sockaddr *)&sin, &sl) == 0 && sin.sin_family == AF_INET) {
        h->port = ntohs(sin.sin_port);
    }
    (void)fcntl(h->fd, F_SETFL, fcntl(h->fd, F_GETFL) | O_NONBLOCK);
    strcpy(h->host, host);
    h->plant = plant;
    h->reset = reset;
    h->substep = substep;
    h->sub = sub;
    h->stroke = stroke;
    h->lockstep = lockstep;
    h->owner_timeout = 2.0;
    uint64_t probe;
    if (eha_random_bytes(&probe, sizeof(probe)) != 0) {
        snprintf(h->err, sizeof(h->err),
                 "no random source for session tokens (getrandom, /dev/urandom)");
        close(h->fd);
        h->fd = -1;
        return EHA_ERR_VALUE;
    }
    return EHA_OK;
}

void eha_hil_request_stop(eha_hil_t *h)
{
    STORE(&h->stop, 1);
}

void eha_hil_close(eha_hil_t *h)
{
    if (h && h->fd >= 0) {
        close(h->fd);
        h->fd = -1;
    }
}

/* Answer req with status; the token is the request's (the OPEN reply's is the new session's). */
static void reply(eha_hil_t *h, const eha_msg_t *req, uint32_t status, uint64_t token, double value,
                  const void *addr, socklen_t len)
{
    eha_msg_t m;
    memset(&m, 0, sizeof(m));
    m.type = (uint16_t)(req->type | EHA_PROTO_REPLY);
    m.token = token;
    m.status = status;
    m.seq = req->seq;
    m.sample = h->sample;
    m.value = value;
    m.time = (double)h->tick * h->substep;
    if (status == EHA_PST_OK) {
        m.time = (double)(h->sample * (uint64_t)h->sub) * h->substep;
    }
    unsigned char buf[EHA_PROTO_SIZE];
    eha_proto_encode(&m, h->key, h->key_len, buf);
    (void)sendto(h->fd, buf, sizeof(buf), MSG_DONTWAIT, (const struct sockaddr *)addr, len);
}

static void refuse(eha_hil_t *h, const eha_msg_t *req, uint32_t status, const void *addr,
                   socklen_t len)
{
    h->stats.refused++;
    reply(h, req, status, req->token, NAN, addr, len);
}

/* The valve to the server's own safe command, from the next sub-step and at once. */
static void apply_safe(eha_hil_t *h)
{
    h->u_next = h->u_held = h->safe_command;
}

/* A silent owner: null the valve, end the session, remember its token for EXPIRED. */
static void expire_owner(eha_hil_t *h)
{
    apply_safe(h);
    h->expired = 1;
    h->expired_token = h->token;
    memcpy(h->expired_addr, h->owner_addr, sizeof(h->expired_addr));
    h->expired_len = h->owner_len;
    h->owned = 0;
    h->stats.owner_timeouts++;
    h->stats.last_timeout_s = (double)h->tick * h->substep;
}

static uint64_t new_token(void)
{
    uint64_t t = 0;
    while (t == 0) {
        if (eha_random_bytes(&t, sizeof(t)) != 0) {
            return 0;
        }
    }
    return t;
}

/* A nonce that opened one of the last EHA_HIL_NONCES sessions: a recorded OPEN replayed. */
static int nonce_used(const eha_hil_t *h, uint64_t nonce)
{
    for (unsigned i = 0; i < EHA_HIL_NONCES; ++i) {
        if (h->nonces[i] == nonce && nonce != 0) {
            return 1;
        }
    }
    return 0;
}

static void start_session(eha_hil_t *h, double y0, int64_t now)
{
    h->reset(h->plant.self, y0);
    h->t0_ns = now;
    h->tick = 0;
    STORE(&h->sample, 0);
    h->cmd_seq = 0;
    h->u_held = h->u_next = h->safe_command;
    h->y_sample = h->plant.measure(h->plant.self);
    h->stats.resets++;
}

/* Advance the free-running plant through every sub-step boundary that is due. */
static void run_ticks(eha_hil_t *h, int64_t now)
{
    const int64_t step_ns = (int64_t)llround(h->substep * 1e9);
    for (;;) {
        const int64_t boundary = h->t0_ns + (int64_t)(h->tick + 1) * step_ns;
        if (now < boundary) {
            return;
        }
        const double late_us = (double)(now - boundary) / 1e3;
        h->stats.lateness_max_us =
            late_us > h->stats.lateness_max_us ? late_us : h->stats.lateness_max_us;
        h->stats.overruns += (now - boundary) > step_ns;
        h->plant.step(h->plant.self, h->u_held);
        h->tick++;
        h->stats.substeps++;
        h->u_held = h->u_next; /* commands received by now act from this boundary on */
        if (h->tick % (uint64_t)h->sub == 0) {
            STORE(&h->sample, h->sample + 1);
            h->stats.samples++;
            h->y_sample = h->plant.measure(h->plant.self);
        }
    }
}

static int same_addr(const void *a, socklen_t alen, const unsigned char *b, uint32_t blen)
{
    return alen == blen && memcmp(a, b, alen) == 0;
}

/* A command's seq must be above the last one applied and within the window. */
static int seq_ok(eha_hil_t *h, uint64_t seq)
{
    return seq > h->cmd_seq && seq - h->cmd_seq <= EHA_PROTO_SEQ_WINDOW;
}

static void handle(eha_hil_t *h, const unsigned char *buf, long len, const void *addr,
                   socklen_t alen, int64_t now)
{
    eha_msg_t m;
    h->stats.requests++;
    const int dec = eha_proto_decode(buf, len, h->key, h->key_len, &m);
    if (dec == -2) {
        h->stats.unauthenticated++; /* never answered: no reflection, no oracle */
        return;
    }
    if (dec != 0 || (m.type & EHA_PROTO_REPLY)) {
        h->stats.malformed++;
        return;
    }
    const int from_owner_addr = h->owned && same_addr(addr, alen, h->owner_addr, h->owner_len);
    if (m.type == EHA_MSG_OPEN) {
        if (from_owner_addr && m.token == 0 && m.seq == h->open_nonce) {
            h->stats.duplicates++; /* its reply was lost: the same one again, nothing reset */
            reply(h, &m, EHA_PST_OK, h->token, h->y_sample, addr, alen);
            return;
        }
        if (h->owned && !(from_owner_addr && m.token == h->token)) {
            if (from_owner_addr) {
                h->stats.forged++; /* the owner's address without its token */
            } else {
                refuse(h, &m, EHA_PST_BUSY, addr, alen);
            }
            return;
        }
        if (nonce_used(h, m.seq)) {
            h->stats.replayed++; /* a recorded OPEN: no session, no reply */
            return;
        }
        if (!(m.value >= 0.0 && m.value <= h->stroke)) {
            refuse(h, &m, EHA_PST_BAD_VALUE, addr, alen);
            return;
        }
        const uint64_t token = new_token();
        if (token == 0) {
            refuse(h, &m, EHA_PST_BUSY, addr, alen);
            return;
        }
        h->owned = 1;
        memcpy(h->owner_addr, addr, alen);
        h->owner_len = alen;
        h->token = token;
        h->open_nonce = m.seq;
        h->nonces[h->nonce_next++ % EHA_HIL_NONCES] = m.seq;
        h->have_read = 0;
        h->expired = 0;
        h->stats.sessions++;
        h->last_heard_ns = now;
        start_session(h, m.value, now);
        reply(h, &m, EHA_PST_OK, h->token, h->y_sample, addr, alen);
        return;
    }
    if (!h->owned) {
        if (h->expired && m.token == h->expired_token &&
            same_addr(addr, alen, h->expired_addr, h->expired_len)) {
            h->stats.refused++; /* the stalled owner learns what the valve holds */
            reply(h, &m, EHA_PST_EXPIRED, m.token, h->u_next, addr, alen);
        } else {
            refuse(h, &m, EHA_PST_NO_SESSION, addr, alen);
        }
        return;
    }
    if (!from_owner_addr) {
        refuse(h, &m, EHA_PST_BUSY, addr, alen);
        return;
    }
    if (m.token != h->token) {
        h->stats.forged++; /* unanswered: a reply would go to the owner */
        return;
    }
    if (m.type == EHA_MSG_READ) {
        if (!h->have_read || m.seq > h->read_seq) { /* fresh: the owner is alive */
            h->have_read = 1;
            h->read_seq = m.seq;
            h->last_heard_ns = now;
        } else {
            h->stats.replayed++; /* answered, but a replay cannot hold the session */
        }
        reply(h, &m, EHA_PST_OK, h->token, h->y_sample, addr, alen);
        return;
    }
    /* Commands: WRITE, SAFE, RESET, CLOSE; only one within the window is the owner speaking. */
    if (!seq_ok(h, m.seq)) {
        if (m.seq <= h->cmd_seq) {
            h->stats.duplicates++; /* duplicated or overtaken: never applied twice */
        } else {
            h->stats.bad_seq++;
        }
        if (m.type != EHA_MSG_WRITE) {
            reply(h, &m, EHA_PST_BAD_SEQ, h->token, NAN, addr, alen);
        }
        return;
    }
    if (m.type == EHA_MSG_RESET && !(m.value >= 0.0 && m.value <= h->stroke)) {
        refuse(h, &m, EHA_PST_BAD_VALUE, addr, alen);
        return;
    }
    h->cmd_seq = m.seq;
    h->last_heard_ns = now;
    switch (m.type) {
    case EHA_MSG_WRITE:
        h->u_next = m.value;
        if (h->lockstep) {
            h->plant.step(h->plant.self, m.value);
            h->tick += (uint64_t)h->sub;
            STORE(&h->sample, h->sample + 1);
            h->stats.samples++;
            h->y_sample = h->plant.measure(h->plant.self);
        }
        break;
    case EHA_MSG_SAFE:
        h->u_next = h->u_held = m.value; /* at once, not from the next sub-step */
        h->stats.safe_acks++;
        reply(h, &m, EHA_PST_OK, h->token, h->u_next, addr, alen);
        break;
    case EHA_MSG_RESET:
        start_session(h, m.value, now);
        h->cmd_seq = m.seq;
        reply(h, &m, EHA_PST_OK, h->token, h->y_sample, addr, alen);
        break;
    default: /* CLOSE: the session ends, and the valve goes to the server's null */
        reply(h, &m, EHA_PST_OK, h->token, h->y_sample, addr, alen);
        apply_safe(h);
        h->owned = 0;
        break;
    }
}

static int serve_loop(eha_hil_t *h);

int eha_hil_serve(eha_hil_t *h)
{
    if (h->fd < 0) {
        return -1;
    }
    eha_rt_sched_setup(h->priority, 0, &h->sched);
    const int lat_fd = eha_rt_cpu_latency_hold();
    h->sched.cpu_latency = lat_fd >= 0;
    const int rc = serve_loop(h);
    eha_rt_cpu_latency_release(lat_fd);
    return rc;
}

static int serve_loop(eha_hil_t *h)
{
    const int64_t step_ns = (int64_t)llround(h->substep * 1e9);
    int started = 0;
    while (!LOAD(&h->stop)) {
        int64_t now = eha_rt_now_ns();
        started |= h->stats.sessions > 0;
        if (started && !h->lockstep) {
            run_ticks(h, now);
        }
        unsigned char buf[EHA_PROTO_SIZE + 16];
        for (int i = 0; i < 64; ++i) {
            struct sockaddr_storage from;
            socklen_t fl = sizeof(from);
            const ssize_t n =
                recvfrom(h->fd, buf, sizeof(buf), MSG_DONTWAIT, (struct sockaddr *)&from, &fl);
            if (n < 0) {
                if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR ||
                    errno == ECONNREFUSED) {
                    break;
                }
                snprintf(h->err, sizeof(h->err), "receive: %s", strerror(errno));
                return -1;
            }
            now = eha_rt_now_ns();
            if (h->stats.sessions > 0 && !h->lockstep) {
                run_ticks(h, now); /* a READ gets the sample of its own arrival time */
            }
            handle(h, buf, (long)n, &from, fl, now);
        }
        if (h->owned && (eha_rt_now_ns() - h->last_heard_ns) > (int64_t)(h->owner_timeout * 1e9)) {
            expire_owner(h); /* the amplifier's watchdog: a silent owner's valve goes to null */
        }
        /* Sleep until the next sub-step boundary or a datagram, whichever is first. */
        int64_t wait_ns = 100000000LL;
        if (h->stats.sessions > 0 && !h->lockstep) {
            const int64_t next = h->t0_ns + (int64_t)(h->tick + 1) * step_ns;
            wait_ns = next - eha_rt_now_ns();
            if (wait_ns <= 0) {
                continue;
            }
        }
        fd_set rf;
        FD_ZERO(&rf);
        FD_SET(h->fd, &rf);
        struct timespec to;
        to.tv_sec = (time_t)(wait_ns / 1000000000LL);
        to.tv_nsec = (long)(wait_ns % 1000000000LL);
        if (pselect(h->fd + 1, &rf, NULL, NULL, &to, NULL) < 0 && errno != EINTR) {
            snprintf(h->err, sizeof(h->err), "select: %s", strerror(errno));
            return -1;
        }
    }
    return 0;
}

eha_status_t eha_hil_configure(eha_hil_t *h, double owner_timeout, int priority,
                               double safe_command)
{
    if (!(owner_timeout > 0.0 && owner_timeout <= 3600.0) || !isfinite(safe_command) ||
        priority < 0 || priority > 99) {
        snprintf(
            h->err, sizeof(h->err),
            "owner timeout must be in (0, 3600] s, priority in 0..99, the safe command finite");
        return EHA_ERR_VALUE;
    }
    h->owner_timeout = owner_timeout;
    h->priority = priority;
    h->safe_command = safe_command;
    h->u_held = h->u_next = safe_command;
    return EHA_OK;
}

eha_status_t eha_hil_set_key(eha_hil_t *h, const unsigned char *key, size_t len)
{
    if (len > EHA_KEY_MAX || (len > 0 && !key)) {
        snprintf(h->err, sizeof(h->err), "the shared key must be 1..%d bytes", EHA_KEY_MAX);
        return EHA_ERR_VALUE;
    }
    memset(h->key, 0, sizeof(h->key));
    if (len > 0) {
        memcpy(h->key, key, len);
    }
    h->key_len = len;
    return EHA_OK;
}

int eha_hil_port(const eha_hil_t *h)
{
    return h->port;
}

const eha_hil_stats_t *eha_hil_stats(const eha_hil_t *h)
{
    return &h->stats;
}

const eha_rt_sched_t *eha_hil_sched(const eha_hil_t *h)
{
    return &h->sched;
}

const char *eha_hil_error(const eha_hil_t *h)
{
    return h->err;
}

uint64_t eha_hil_sample(const eha_hil_t *h)
{
    return LOAD(&h->sample);
}

double eha_hil_command(const eha_hil_t *h)
{
    return h->u_next;
}

size_t eha_sizeof_hil_stats(void)
{
    return sizeof(eha_hil_stats_t);
}

size_t eha_sizeof_hil(void)
{
    return sizeof(eha_hil_t);
}
