/* The HIL server: a plant behind UDP (protocol v2), free-running or lock-step. */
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
    h->next_session = 1;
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

static void reply(eha_hil_t *h, const eha_msg_t *req, uint32_t status, const void *addr,
                  socklen_t len)
{
    eha_msg_t m;
    memset(&m, 0, sizeof(m));
    m.type = (uint16_t)(req->type | EHA_PROTO_REPLY);
    m.session = status == EHA_PST_OK ? h->session : 0;
    m.status = status;
    m.seq = req->seq;
    m.sample = h->sample;
    m.value = status == EHA_PST_OK ? h->y_sample : NAN;
    m.time = (double)h->tick * h->substep;
    if (status == EHA_PST_OK) {
        m.time = (double)(h->sample * (uint64_t)h->sub) * h->substep;
    }
    unsigned char buf[EHA_PROTO_SIZE];
    eha_proto_encode(&m, buf);
    (void)sendto(h->fd, buf, sizeof(buf), MSG_DONTWAIT, (const struct sockaddr *)addr, len);
}

static void start_session(eha_hil_t *h, double y0, int64_t now)
{
    h->reset(h->plant.self, y0);
    h->t0_ns = now;
    h->tick = 0;
    STORE(&h->sample, 0);
    h->have_write = 0;
    h->u_held = h->u_next = 0.0;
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

static void handle(eha_hil_t *h, const unsigned char *buf, long len, const void *addr,
                   socklen_t alen, int64_t now)
{
    eha_msg_t m;
    h->stats.requests++;
    if (eha_proto_decode(buf, len, &m) != 0 || (m.type & EHA_PROTO_REPLY)) {
        h->stats.malformed++;
        return;
    }
    const int from_owner =
        h->owned && alen == h->owner_len && memcmp(addr, h->owner_addr, alen) == 0;
    const int owner_gone = h->owned && (now - h->last_heard_ns) > (int64_t)(h->owner_timeout * 1e9);
    if (m.type == EHA_MSG_OPEN) {
        if (h->owned && !from_owner && !owner_gone) {
            h->stats.refused++;
            reply(h, &m, EHA_PST_BUSY, addr, alen);
            return;
        }
        if (!(m.value >= 0.0 && m.value <= h->stroke)) {
            h->stats.refused++;
            reply(h, &m, EHA_PST_BAD_VALUE, addr, alen);
            return;
        }
        h->owned = 1;
        memcpy(h->owner_addr, addr, alen);
        h->owner_len = alen;
        h->session = h->next_session++;
        h->stats.sessions++;
        h->last_heard_ns = now;
        start_session(h, m.value, now);
        m.seq = 0;
        reply(h, &m, EHA_PST_OK, addr, alen);
        return;
    }
    if (!from_owner) {
        h->stats.refused++;
        if (m.type != EHA_MSG_WRITE) {
            reply(h, &m, h->owned ? EHA_PST_BUSY : EHA_PST_NO_SESSION, addr, alen);
        }
        return;
    }
    if (m.session != h->session) {
        h->stats.refused++;
        if (m.type != EHA_MSG_WRITE) {
            reply(h, &m, EHA_PST_NO_SESSION, addr, alen);
        }
        return;
    }
    h->last_heard_ns = now;
    switch (m.type) {
    case EHA_MSG_READ:
        reply(h, &m, EHA_PST_OK, addr, alen);
        break;
    case EHA_MSG_WRITE:
        if (h->have_write && m.seq <= h->last_write) {
            h->stats.duplicates++; /* duplicated or overtaken: never applied twice */
            break;
        }
        h->have_write = 1;
        h->last_write = m.seq;
        if (h->lockstep) {
            h->plant.step(h->plant.self, m.value);
            h->tick += (uint64_t)h->sub;
            STORE(&h->sample, h->sample + 1);
            h->stats.samples++;
            h->y_sample = h->plant.measure(h->plant.self);
        } else {
            h->u_next = m.value;
        }
        break;
    case EHA_MSG_RESET:
        if (!(m.value >= 0.0 && m.value <= h->stroke)) {
            h->stats.refused++;
            reply(h, &m, EHA_PST_BAD_VALUE, addr, alen);
            break;
        }
        start_session(h, m.value, now);
        reply(h, &m, EHA_PST_OK, addr, alen);
        break;
    case EHA_MSG_CLOSE:
        reply(h, &m, EHA_PST_OK, addr, alen);
        h->owned = 0; /* the plant keeps running on the last command, as a valve would */
        break;
    default:
        h->stats.malformed++;
        break;
    }
}

int eha_hil_serve(eha_hil_t *h)
{
    if (h->fd < 0) {
        return -1;
    }
    eha_rt_sched_setup(h->priority, 0, &h->sched);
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
            h->owned = 0; /* a silent owner loses the session; the plant holds its command */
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

void eha_hil_configure(eha_hil_t *h, double owner_timeout, int priority)
{
    h->owner_timeout = owner_timeout > 0.0 && isfinite(owner_timeout) ? owner_timeout : 2.0;
    h->priority = priority < 0 ? 0 : priority > 99 ? 99 : priority;
}

int eha_hil_port(const eha_hil_t *h)
{
    return h->port;
}

const eha_hil_stats_t *eha_hil_stats(const eha_hil_t *h)
{
    return &h->stats;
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
