/* I/O driver: a HIL plant over UDP, protocol v3, every reply checked. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/io_udp.h"

#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netdb.h>
#include <netinet/in.h>
#include <stdio.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <unistd.h>

#include "eha/rt/clock.h"
#include "eha/rt/proto.h"

eha_status_t eha_io_udp_init(eha_io_udp_t *d, const char *host, int port, double open_timeout)
{
    if (!d || !host) {
        return EHA_ERR_ARG;
    }
    memset(d, 0, sizeof(*d));
    d->fd = -1;
    if (strlen(host) == 0 || strlen(host) >= sizeof(d->host)) {
        snprintf(d->err, sizeof(d->err), "bad host name");
        return EHA_ERR_VALUE;
    }
    if (port < 1 || port > 65535) {
        snprintf(d->err, sizeof(d->err), "port %d out of range 1..65535", port);
        return EHA_ERR_VALUE;
    }
    if (!(open_timeout > 0.0) || !isfinite(open_timeout)) {
        snprintf(d->err, sizeof(d->err), "open timeout must be > 0 s");
        return EHA_ERR_VALUE;
    }
    strcpy(d->host, host);
    d->port = port;
    d->open_timeout = open_timeout;
    d->safe_timeout = 0.5;
    d->safe_retry = 0.02;
    d->safe_held = NAN;
    return EHA_OK;
}

eha_status_t eha_io_udp_configure(eha_io_udp_t *d, const unsigned char *key, size_t key_len,
                                  double safe_timeout, double safe_retry)
{
    if (!d || key_len > EHA_KEY_MAX || (key_len > 0 && !key)) {
        return EHA_ERR_ARG;
    }
    if (!(safe_timeout > 0.0 && safe_timeout <= 10.0) ||
        !(safe_retry > 0.0 && safe_retry <= safe_timeout)) {
        snprintf(d->err, sizeof(d->err),
                 "safe acknowledgement: timeout in (0, 10] s, retry in (0, timeout] s");
        return EHA_ERR_VALUE;
    }
    memset(d->key, 0, sizeof(d->key));
    if (key_len > 0) {
        memcpy(d->key, key, key_len);
    }
    d->key_len = key_len;
    d->safe_timeout = safe_timeout;
    d->safe_retry = safe_retry;
    return EHA_OK;
}

static void set_err(eha_io_udp_t *d, const char *what, int e)
{
    snprintf(d->err, sizeof(d->err), "%s:%d: %s%s%s", d->host, d->port, what, e ? ": " : "",
             e ? strerror(e) : "");
}

static int send_msg(eha_io_udp_t *d, uint16_t type, uint64_t token, uint64_t seq, double value)
{
    eha_msg_t m;
    memset(&m, 0, sizeof(m));
    m.type = type;
    m.token = token;
    m.seq = seq;
    m.value = value;
    unsigned char buf[EHA_PROTO_SIZE];
    eha_proto_encode(&m, d->key, d->key_len, buf);
    const ssize_t n = send(d->fd, buf, sizeof(buf), MSG_DONTWAIT);
    if (n == (ssize_t)sizeof(buf)) {
        d->sent++;
        return 0;
    }
    /* A refused earlier datagram (ICMP) shows up on a later send; the full
     * socket buffer of a dead peer too: neither blocks the loop. */
    return errno == ECONNREFUSED ? -2 : -1;
}

/* Wait for a reply of type want and seq; 1 got it, 0 deadline passed, -1 error. */
static int wait_reply(eha_io_udp_t *d, uint16_t want, uint64_t seq, int64_t deadline_ns,
                      eha_msg_t *m)
{
    for (;;) {
        const int64_t left = deadline_ns - eha_rt_now_ns();
        if (left <= 0) {
            return 0;
        }
        fd_set rf;
        FD_ZERO(&rf);
        FD_SET(d->fd, &rf);
        struct timespec to;
        to.tv_sec = (time_t)(left / 1000000000LL);
        to.tv_nsec = (long)(left % 1000000000LL);
        const int r = pselect(d->fd + 1, &rf, NULL, NULL, &to, NULL);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            set_err(d, "select", errno);
            return -1;
        }
        if (r == 0) {
            return 0;
        }
        unsigned char buf[EHA_PROTO_SIZE + 8];
        const ssize_t n = recv(d->fd, buf, sizeof(buf), MSG_DONTWAIT);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK || errno == EINTR) {
                continue;
            }
            set_err(
                d, errno == ECONNREFUSED ? "nothing listens there (connection refused)" : "receive",
                errno == ECONNREFUSED ? 0 : errno);
            return -1;
        }
        d->received++;
        const int dec = eha_proto_decode(buf, (long)n, d->key, d->key_len, m);
        if (dec == -2) {
            d->unauthenticated++;
            continue;
        }
        if (dec != 0 || m->type != (want | EHA_PROTO_REPLY) || m->seq != seq) {
            d->dropped++; /* garbage, or the late reply of an earlier request */
            continue;
        }
        if (d->key_len > 0 && want != EHA_MSG_OPEN && m->token != d->token) {
            /* Authenticated, yet another session's: the server never sends that, so it is a
             * recorded reply replayed.  Dropped: the server's own reply is still to come. */
            d->replayed++;
            continue;
        }
        return 1;
    }
}

/* The checks every reply of this session passes; 0, or -1 with the cause in err. */
static int check_reply(eha_io_udp_t *d, const char *what, const eha_msg_t *r)
{
    if (r->token != d->token) {
        snprintf(d->err, sizeof(d->err),
                 "%s:%d: the reply to %s carries another session's token (%016llx, not this "
                 "session's)",
                 d->host, d->port, what, (unsigned long long)r->token);
        return -1;
    }
    if (r->status == EHA_PST_EXPIRED) {
        snprintf(d->err, sizeof(d->err),
                 "%s:%d: the HIL server ended this session after its owner timeout (this client "
                 "was silent) and holds %g V",
                 d->host, d->port, r->value);
        return -1;
    }
    if (r->status != EHA_PST_OK) {
        snprintf(d->err, sizeof(d->err), "%s:%d: the HIL server refused %s: %s (status %u)",
                 d->host, d->port, what, eha_proto_status_name(r->status), (unsigned)r->status);
        return -1;
    }
    if (!isfinite(r->time)) {
        snprintf(d->err, sizeof(d->err), "%s:%d: the reply to %s has a non-finite time stamp",
                 d->host, d->port, what);
        return -1;
    }
    if (r->time < d->plant_time) {
        snprintf(d->err, sizeof(d->err),
                 "%s:%d: the plant's time stamp ran backwards (%.9g s after %.9g s)", d->host,
                 d->port, r->time, d->plant_time);
        return -1;
    }
    if (d->have_sample && r->sample < d->last_sample) {
        snprintf(d->err, sizeof(d->err),
                 "%s:%d: the plant's sample index ran backwards (%llu after %llu)", d->host,
                 d->port, (unsigned long long)r->sample, (unsigned long long)d->last_sample);
        return -1;
    }
    return 0;
}

static int udp_open(void *self, double y0, double *y)
{
    eha_io_udp_t *d = self;
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof(hints));
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    char port[16];
    snprintf(port, sizeof(port), "%d", d->port);
    const int gai = getaddrinfo(d->host, port, &hints, &res);
    if (gai != 0 || !res) {
        snprintf(d->err, sizeof(d->err), "cannot resolve %s: %s", d->host, gai_strerror(gai));
        return EHA_IO_ERROR;
    }
    d->fd = socket(res->ai_family, res->ai_socktype, res->ai_protocol);
    if (d->fd < 0 || connect(d->fd, res->ai_addr, res->ai_addrlen) != 0) {
        set_err(d, "cannot reach", errno);
        freeaddrinfo(res);
        return EHA_IO_ERROR;
    }
    freeaddrinfo(res);
    uint64_t nonce = 0;
    if (eha_random_bytes(&nonce, sizeof(nonce)) != 0) {
        set_err(d, "no random source (getrandom, /dev/urandom)", 0);
        return EHA_IO_ERROR;
    }
    eha_msg_t r;
    const int tries = 4;
    for (int i = 0; i < tries; ++i) {
        if (send_msg(d, EHA_MSG_OPEN, 0, nonce, y0) == -2) {
            set_err(d, "nothing listens there (connection refused)", 0);
            return EHA_IO_ERROR;
        }
        const int64_t dl = eha_rt_now_ns() + (int64_t)(d->open_timeout / tries * 1e9);
        const int got = wait_reply(d, EHA_MSG_OPEN, nonce, dl, &r);
        if (got < 0) {
            return EHA_IO_ERROR;
        }
        if (got == 1) {
            if (r.status == EHA_PST_BUSY) {
                set_err(d, "the HIL plant is in use by another client", 0);
                return EHA_IO_ERROR;
            }
            if (r.status != EHA_PST_OK) {
                snprintf(d->err, sizeof(d->err), "%s:%d refused the start position %g mm: %s",
                         d->host, d->port, y0, eha_proto_status_name(r.status));
                return EHA_IO_ERROR;
            }
            if (r.token == 0 || !isfinite(r.time)) {
                set_err(d, "the HIL server's OPEN reply has no session token or time stamp", 0);
                return EHA_IO_ERROR;
            }
            d->token = r.token;
            d->have_sample = 0;
            d->cmd_seq = 0;
            d->plant_time = r.time;
            *y = r.value;
            return EHA_IO_OK;
        }
    }
    snprintf(d->err, sizeof(d->err), "no reply from a HIL plant at %s:%d within %g s%s", d->host,
             d->port, d->open_timeout,
             d->unauthenticated ? " (replies with the wrong key were dropped)"
             : d->key_len       ? " (does the server have the same --key?)"
                                : "");
    return EHA_IO_ERROR;
}

static int udp_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    eha_io_udp_t *d = self;
    eha_msg_t r;
    if (deadline_ns <= eha_rt_now_ns()) {
        return EHA_IO_TIMEOUT; /* the loop is late itself: a reading now would be too */
    }
    if (send_msg(d, EHA_MSG_READ, d->token, k, 0.0) == -2) {
        set_err(d, "the HIL plant went away (connection refused)", 0);
        return EHA_IO_ERROR;
    }
    const int got = wait_reply(d, EHA_MSG_READ, k, deadline_ns, &r);
    if (got < 0) {
        return EHA_IO_ERROR;
    }
    if (got == 0) {
        return EHA_IO_TIMEOUT;
    }
    if (check_reply(d, "READ", &r) != 0) {
        return EHA_IO_ERROR;
    }
    d->plant_time = r.time;
    if (d->have_sample && r.sample == d->last_sample) {
        return EHA_IO_STALE;
    }
    d->have_sample = 1;
    d->last_sample = r.sample;
    *y = r.value;
    return EHA_IO_OK;
}

static int udp_write(void *self, uint64_t k, double u)
{
    eha_io_udp_t *d = self;
    d->cmd_seq = k + 1; /* commands count from 1 */
    if (send_msg(d, EHA_MSG_WRITE, d->token, d->cmd_seq, u) == -2) {
        set_err(d, "the HIL plant went away (connection refused)", 0);
        return EHA_IO_ERROR;
    }
    return EHA_IO_OK; /* a datagram the network drops is the watchdog's business */
}

static int udp_safe(void *self, double u)
{
    eha_io_udp_t *d = self;
    d->safe_tries = 0;
    if (d->fd < 0) {
        set_err(d, "the safe command was not sent: no connection", 0);
        return EHA_IO_ERROR;
    }
    const int64_t t_end = eha_rt_now_ns() + (int64_t)(d->safe_timeout * 1e9);
    const int64_t retry_ns = (int64_t)(d->safe_retry * 1e9);
    int busy_seq = 0;
    while (eha_rt_now_ns() < t_end) {
        const uint64_t seq = ++d->cmd_seq;
        d->safe_tries++;
        if (send_msg(d, EHA_MSG_SAFE, d->token, seq, u) == -2) {
            set_err(d, "the safe command was not acknowledged: the HIL plant went away", 0);
            return EHA_IO_ERROR;
        }
        const int64_t dl = eha_rt_now_ns() + retry_ns;
        eha_msg_t r;
        const int got = wait_reply(d, EHA_MSG_SAFE, seq, dl < t_end ? dl : t_end, &r);
        if (got < 0) {
            return EHA_IO_ERROR;
        }
        if (got == 0) {
            continue;
        }
        if (r.status == EHA_PST_BAD_SEQ && r.token == d->token && busy_seq++ < 8) {
            continue; /* a duplicated request was applied first: try the next seq */
        }
        if (r.token == d->token && (r.status == EHA_PST_OK || r.status == EHA_PST_EXPIRED)) {
            d->safe_held = r.value;
            if (r.value == u) {
                return r.status == EHA_PST_OK ? EHA_IO_OK : EHA_IO_HELD;
            }
            snprintf(d->err, sizeof(d->err),
                     "%s:%d: the HIL server holds %g V, not the safe command %g V%s", d->host,
                     d->port, r.value, u,
                     r.status == EHA_PST_EXPIRED ? " (its owner timeout ended the session)" : "");
            return EHA_IO_ERROR;
        }
        (void)check_reply(d, "the safe command", &r);
        return EHA_IO_ERROR;
    }
    snprintf(d->err, sizeof(d->err),
             "%s:%d: no acknowledgement of the safe command within %g s (%d tries)", d->host,
             d->port, d->safe_timeout, d->safe_tries);
    return EHA_IO_TIMEOUT;
}

static void udp_close(void *self)
{
    eha_io_udp_t *d = self;
    if (d->fd >= 0) {
        (void)send_msg(d, EHA_MSG_CLOSE, d->token, ++d->cmd_seq, 0.0);
        close(d->fd);
        d->fd = -1;
    }
}

static const char *udp_error(void *self)
{
    const eha_io_udp_t *d = self;
    return d->err;
}

size_t eha_sizeof_io_udp(void)
{
    return sizeof(eha_io_udp_t);
}

eha_io_t eha_io_udp_interface(eha_io_udp_t *d)
{
    eha_io_t io = { d,        udp_open,  udp_read,  udp_write,
                    udp_safe, udp_close, udp_error, EHA_IO_CONFIRMS_ACK,
                    0 };
    return io;
}

int eha_io_udp_loopback(const char *host)
{
    struct addrinfo hints, *res = NULL;
    memset(&hints, 0, sizeof(hints));
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    if (!host || !host[0] || getaddrinfo(host, NULL, &hints, &res) != 0 || !res) {
        return 0;
    }
    int all = 1;
    for (const struct addrinfo *a = res; a; a = a->ai_next) {
        const struct sockaddr_in *sin = (const struct sockaddr_in *)(const void *)a->ai_addr;
        all &= (ntohl(sin->sin_addr.s_addr) >> 24) == 127u;
    }
    freeaddrinfo(res);
    return all;
}
