/* I/O driver: a HIL plant over UDP, protocol v2. */
#define _POSIX_C_SOURCE 200809L

#include "eha/rt/io_udp.h"

#include <errno.h>
#include <math.h>
#include <netdb.h>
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
    return EHA_OK;
}

static void set_err(eha_io_udp_t *d, const char *what, int e)
{
    snprintf(d->err, sizeof(d->err), "%s:%d: %s%s%s", d->host, d->port, what, e ? ": " : "",
             e ? strerror(e) : "");
}

static int send_msg(eha_io_udp_t *d, const eha_msg_t *m)
{
    unsigned char buf[EHA_PROTO_SIZE];
    eha_proto_encode(m, buf);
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
        if (eha_proto_decode(buf, (long)n, m) != 0 || m->type != (want | EHA_PROTO_REPLY) ||
            m->seq != seq) {
            d->dropped++;
            continue;
        }
        return 1;
    }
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
    eha_msg_t m, r;
    memset(&m, 0, sizeof(m));
    m.type = EHA_MSG_OPEN;
    m.value = y0;
    const int tries = 4;
    for (int i = 0; i < tries; ++i) {
        if (send_msg(d, &m) == -2) {
            set_err(d, "nothing listens there (connection refused)", 0);
            return EHA_IO_ERROR;
        }
        const int64_t dl = eha_rt_now_ns() + (int64_t)(d->open_timeout / tries * 1e9);
        const int got = wait_reply(d, EHA_MSG_OPEN, 0, dl, &r);
        if (got < 0) {
            return EHA_IO_ERROR;
        }
        if (got == 1) {
            if (r.status == EHA_PST_BUSY) {
                set_err(d, "the HIL plant is in use by another client", 0);
                return EHA_IO_ERROR;
            }
            if (r.status != EHA_PST_OK) {
                snprintf(d->err, sizeof(d->err), "%s:%d refused the start position %g mm", d->host,
                         d->port, y0);
                return EHA_IO_ERROR;
            }
            d->session = r.session;
            d->have_sample = 0;
            d->last_seq = 0;
            d->plant_time = r.time;
            *y = r.value;
            return EHA_IO_OK;
        }
    }
    snprintf(d->err, sizeof(d->err), "no reply from a HIL plant at %s:%d within %g s", d->host,
             d->port, d->open_timeout);
    return EHA_IO_ERROR;
}

static int udp_read(void *self, uint64_t k, int64_t deadline_ns, double *y)
{
    eha_io_udp_t *d = self;
    eha_msg_t m, r;
    memset(&m, 0, sizeof(m));
    m.type = EHA_MSG_READ;
    m.session = d->session;
    m.seq = k;
    const int s = send_msg(d, &m);
    if (s == -2) {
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
    if (r.status == EHA_PST_NO_SESSION || r.status == EHA_PST_BUSY) {
        set_err(d, "the HIL plant dropped this session", 0);
        return EHA_IO_ERROR;
    }
    if (d->have_sample && r.sample <= d->last_sample) {
        return EHA_IO_STALE;
    }
    d->have_sample = 1;
    d->last_sample = r.sample;
    d->plant_time = r.time;
    *y = r.value;
    return EHA_IO_OK;
}

static int udp_write(void *self, uint64_t k, double u)
{
    eha_io_udp_t *d = self;
    eha_msg_t m;
    memset(&m, 0, sizeof(m));
    m.type = EHA_MSG_WRITE;
    m.session = d->session;
    m.seq = k;
    m.value = u;
    d->last_seq = k;
    const int s = send_msg(d, &m);
    if (s == -2) {
        set_err(d, "the HIL plant went away (connection refused)", 0);
        return EHA_IO_ERROR;
    }
    return EHA_IO_OK; /* a datagram the network drops is the watchdog's business */
}

static int udp_safe(void *self, double u)
{
    eha_io_udp_t *d = self;
    if (d->fd < 0) {
        return EHA_IO_ERROR;
    }
    eha_msg_t m;
    memset(&m, 0, sizeof(m));
    m.type = EHA_MSG_WRITE;
    m.session = d->session;
    m.seq = d->last_seq + 1;
    m.value = u;
    d->last_seq = m.seq;
    const int a = send_msg(d, &m), b = send_msg(d, &m);
    return (a == 0 || b == 0) ? EHA_IO_OK : EHA_IO_ERROR;
}

static void udp_close(void *self)
{
    eha_io_udp_t *d = self;
    if (d->fd >= 0) {
        eha_msg_t m;
        memset(&m, 0, sizeof(m));
        m.type = EHA_MSG_CLOSE;
        m.session = d->session;
        (void)send_msg(d, &m);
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
    eha_io_t io = { d, udp_open, udp_read, udp_write, udp_safe, udp_close, udp_error };
    return io;
}
