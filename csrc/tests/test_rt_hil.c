/* HIL protocol v3, the HIL server and the UDP driver on loopback; the Comedi
 * driver at its library boundary (no card here).  Behaviour only, no timing. */
#define _POSIX_C_SOURCE 200809L

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <time.h>
#include <unistd.h>

#include "check.h"
#include "eha/plant/linear.h"
#include "eha/rt/auth.h"
#include "eha/rt/hil.h"
#include "eha/rt/io_comedi.h"
#include "eha/rt/io_udp.h"
#include "eha/rt/loop.h"
#include "eha/rt/proto.h"
#include "eha/run/runner.h"

#define N 200

static const double PHI[9] = { 1.887, -1.056, 0.1695, 1, 0, 0, 0, 1, 0 };
static const double GAM[3] = { 1, 0, 0 };
static const double PSI[3] = { -0.03093, 0.3836, -0.2738 };

static void plant_reset(void *self, double y0)
{
    eha_plant_linear_t *p = self;
    const double g = y0 / (PSI[0] + PSI[1] + PSI[2]);
    const double x0[3] = { g, g, g };
    eha_plant_linear_reset(p, x0);
}

static void pid_config(eha_controller_config_t *c)
{
    memset(c, 0, sizeof(*c));
    c->kind = EHA_CTRL_PID;
    c->kp = 1.8;
    c->ki = 0.03;
    c->kd = 0.16;
    c->ff_nb = c->ff_na = 1;
    c->ff_b[0] = c->ff_a[0] = 1.0;
    c->u_min = -10;
    c->u_max = 10;
    c->y_min = -INFINITY;
    c->y_max = INFINITY;
}

static void rt_config(eha_rt_config_t *c, double ts)
{
    eha_rt_config_default(c); /* then what these tests need: no frozen check, normal scheduling */
    c->frozen_time = 0.0;
    c->priority = 0;
    c->lock_memory = 0;
    c->ts = ts;
    c->read_timeout = 0.6 * ts;
    c->watchdog = 3;
    c->y_lo = -10;
    c->y_hi = 310;
    c->rate_max = 1e4;
    c->u_safe = 0.0;
    c->start_tolerance = 1.0;
}

static void hex(const unsigned char *d, char *out)
{
    for (int i = 0; i < EHA_SHA256_SIZE; ++i) {
        snprintf(out + 2 * i, 3, "%02x", d[i]);
    }
}

/* SHA-256 against FIPS 180-2's examples, HMAC-SHA-256 against RFC 4231's test cases. */
static void test_sha256_hmac_vectors(void)
{
    unsigned char d[EHA_SHA256_SIZE];
    char h[2 * EHA_SHA256_SIZE + 1];
    eha_sha256("abc", 3, d);
    hex(d, h);
    CHECK(strcmp(h, "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad") == 0);
    eha_sha256("", 0, d);
    hex(d, h);
    CHECK(strcmp(h, "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855") == 0);
    const char *m448 = "abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq";
    eha_sha256(m448, strlen(m448), d);
    hex(d, h);
    CHECK(strcmp(h, "248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1") == 0);
    eha_sha256_t s;
    eha_sha256_init(&s);
    static char a1000[1000];
    memset(a1000, 'a', sizeof(a1000));
    for (int i = 0; i < 1000; ++i) {
        eha_sha256_update(&s, a1000, sizeof(a1000)); /* one million 'a', in pieces */
    }
    eha_sha256_final(&s, d);
    hex(d, h);
    CHECK(strcmp(h, "cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0") == 0);

    unsigned char key[131];
    memset(key, 0x0b, 20);
    eha_hmac_sha256(key, 20, "Hi There", 8, d); /* RFC 4231 case 1 */
    hex(d, h);
    CHECK(strcmp(h, "b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7") == 0);
    eha_hmac_sha256((const unsigned char *)"Jefe", 4, "what do ya want for nothing?", 28, d);
    hex(d, h); /* case 2 */
    CHECK(strcmp(h, "5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843") == 0);
    unsigned char dd[50];
    memset(key, 0xaa, 20);
    memset(dd, 0xdd, sizeof(dd));
    eha_hmac_sha256(key, 20, dd, sizeof(dd), d); /* case 3 */
    hex(d, h);
    CHECK(strcmp(h, "773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe") == 0);
    memset(key, 0xaa, sizeof(key));
    const char *big = "Test Using Larger Than Block-Size Key - Hash Key First";
    eha_hmac_sha256(key, 131, big, strlen(big), d); /* case 6: a key longer than the block */
    hex(d, h);
    CHECK(strcmp(h, "60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54") == 0);
    const char *big2 = "This is a test using a larger than block-size key and a larger than "
                       "block-size data. The key needs to be hashed before being used by the "
                       "HMAC algorithm.";
    eha_hmac_sha256(key, 131, big2, strlen(big2), d); /* case 7 */
    hex(d, h);
    CHECK(strcmp(h, "9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2") == 0);
    CHECK(eha_auth_equal(d, d, sizeof(d)) == 1);
    unsigned char e[EHA_SHA256_SIZE];
    memcpy(e, d, sizeof(e));
    e[31] ^= 1;
    CHECK(eha_auth_equal(d, e, sizeof(e)) == 0);
    uint64_t r1 = 0, r2 = 0;
    CHECK(eha_random_bytes(&r1, sizeof(r1)) == 0 && eha_random_bytes(&r2, sizeof(r2)) == 0);
    CHECK(r1 != r2);
}

static void test_proto(void)
{
    eha_msg_t m = { EHA_MSG_WRITE, 0x0123456789abcdefULL, 0, 123456789012ULL, 5, -2.5, 0.125 }, r;
    unsigned char buf[EHA_PROTO_SIZE];
    eha_proto_encode(&m, NULL, 0, buf);
    CHECK(memcmp(buf, "EHA3", 4) == 0 && buf[4] == 3 && buf[5] == 0 && buf[6] == 3);
    CHECK(buf[8] == 0xef && buf[15] == 0x01);               /* little-endian token */
    CHECK(buf[24] == (123456789012ULL & 0xff));             /* and seq */
    for (int i = EHA_PROTO_BODY; i < EHA_PROTO_SIZE; ++i) { /* no key: no MAC */
        CHECK(buf[i] == 0);
    }
    CHECK(eha_proto_decode(buf, EHA_PROTO_SIZE, NULL, 0, &r) == 0);
    CHECK(r.type == m.type && r.token == m.token && r.seq == m.seq && r.sample == 5);
    CHECK(r.value == -2.5 && r.time == 0.125);
    CHECK(eha_proto_decode(buf, EHA_PROTO_SIZE - 1, NULL, 0, &r) == -1); /* size */
    unsigned char bad[EHA_PROTO_SIZE];
    memcpy(bad, buf, sizeof(bad));
    bad[0] = 'X';
    CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, NULL, 0, &r) == -1); /* magic */
    memcpy(bad, buf, sizeof(bad));
    bad[4] = 2;
    CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, NULL, 0, &r) == -1); /* version */
    memcpy(bad, buf, sizeof(bad));
    bad[6] = 9;
    CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, NULL, 0, &r) == -1); /* type */
    memcpy(bad, buf, sizeof(bad));
    bad[21] = 1;
    CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, NULL, 0, &r) == -1); /* reserved */
    m.value = NAN;
    eha_proto_encode(&m, NULL, 0, bad);
    CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, NULL, 0, &r) == -1); /* a NaN request */
    /* with a key: the MAC covers every byte before it; a flipped bit or another key fails */
    const unsigned char key[] = "a shared key", other[] = "another key";
    m.value = 1.5;
    eha_proto_encode(&m, key, sizeof(key) - 1, buf);
    CHECK(eha_proto_decode(buf, EHA_PROTO_SIZE, key, sizeof(key) - 1, &r) == 0 && r.value == 1.5);
    CHECK(eha_proto_decode(buf, EHA_PROTO_SIZE, other, sizeof(other) - 1, &r) == -2);
    for (int i = 0; i < EHA_PROTO_SIZE; i += 7) {
        memcpy(bad, buf, sizeof(bad));
        bad[i] ^= 0x10;
        CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, key, sizeof(key) - 1, &r) != 0);
    }
    eha_proto_encode(&m, NULL, 0, bad); /* an unauthenticated datagram to a keyed peer */
    CHECK(eha_proto_decode(bad, EHA_PROTO_SIZE, key, sizeof(key) - 1, &r) == -2);
    CHECK(strcmp(eha_proto_status_name(EHA_PST_EXPIRED), "expired") == 0);
    CHECK(strcmp(eha_proto_status_name(99), "unknown") == 0);
}

typedef struct {
    eha_plant_linear_t plant;
    eha_hil_t hil;
    pthread_t th;
} server_t;

static void *serve(void *arg)
{
    server_t *s = arg;
    eha_hil_serve(&s->hil);
    return NULL;
}

static void server_start(server_t *s, int lockstep, double substep)
{
    CHECK(eha_plant_linear_init(&s->plant, 3, PHI, GAM, PSI, -10, 10, 0, 0.02, 0, 3) == EHA_OK);
    CHECK(eha_hil_init(&s->hil, "127.0.0.1", 0, eha_plant_linear_interface(&s->plant), plant_reset,
                       substep, 1, 300.0, lockstep) == EHA_OK);
    CHECK(s->hil.port > 0);
    CHECK(pthread_create(&s->th, NULL, serve, s) == 0);
}

static void nap(void)
{
    struct timespec ts = { 0, 500000 };
    nanosleep(&ts, NULL);
}

static void server_stop(server_t *s)
{
    eha_hil_request_stop(&s->hil);
    pthread_join(s->th, NULL);
    eha_hil_close(&s->hil);
}

/* A raw client socket for protocol checks. */
static int raw_socket(int port)
{
    const int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in a;
    memset(&a, 0, sizeof(a));
    a.sin_family = AF_INET;
    a.sin_port = htons((uint16_t)port);
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connect(fd, (struct sockaddr *)&a, sizeof(a));
    struct timeval tv = { 0, 300000 };
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof(tv));
    return fd;
}

static const unsigned char *ASK_KEY; /* the key raw clients sign with (NULL: none) */
static size_t ASK_KEY_LEN;

/* Send one request; wait for its reply (a reply of another seq is skipped) unless none is due. */
static int ask(int fd, uint16_t type, uint64_t token, uint64_t seq, double value, eha_msg_t *r)
{
    eha_msg_t m = { type, token, 0, seq, 0, value, 0 };
    unsigned char buf[EHA_PROTO_SIZE];
    eha_proto_encode(&m, ASK_KEY, ASK_KEY_LEN, buf);
    send(fd, buf, sizeof(buf), 0);
    if (type == EHA_MSG_WRITE) {
        return 0;
    }
    for (;;) {
        unsigned char in[128];
        const ssize_t n = recv(fd, in, sizeof(in), 0);
        if (n <= 0) {
            return -1; /* no reply within the socket's 0.3 s */
        }
        const int st = eha_proto_decode(in, (long)n, ASK_KEY, ASK_KEY_LEN, r);
        if (st != 0 || r->seq == seq) {
            return st;
        }
    }
}

static server_t S;

static void test_sessions_and_bad_datagrams(void)
{
    server_start(&S, 1, 0.005);
    const int a = raw_socket(S.hil.port), b = raw_socket(S.hil.port);
    eha_msg_t r;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 11, 1e9, &r) == 0 && r.status == EHA_PST_BAD_VALUE);
    CHECK(ask(a, EHA_MSG_OPEN, 0, 12, -1, &r) == 0 && r.status == EHA_PST_BAD_VALUE);
    CHECK(ask(a, EHA_MSG_OPEN, 0, 13, 50, &r) == 0 && r.status == EHA_PST_OK);
    const uint64_t tok = r.token;
    CHECK(tok != 0 && r.seq == 13); /* a random token; the nonce echoed */
    CHECK(fabs(r.value - 50) < 0.2 && r.sample == 0);
    /* a second client is refused, and told so, with or without the token */
    CHECK(ask(b, EHA_MSG_OPEN, 0, 1, 50, &r) == 0 && r.status == EHA_PST_BUSY);
    CHECK(ask(b, EHA_MSG_READ, tok, 0, 0, &r) == 0 && r.status == EHA_PST_BUSY);
    /* garbage of every kind is counted and dropped; the server keeps serving */
    unsigned char junk[EHA_PROTO_SIZE] = { 0 };
    send(a, junk, 5, 0);
    send(a, junk, sizeof(junk), 0);
    eha_msg_t nanreset = { EHA_MSG_RESET, tok, 0, 1, 0, NAN, 0 };
    eha_proto_encode(&nanreset, NULL, 0, junk);
    send(a, junk, sizeof(junk), 0);
    CHECK(ask(a, EHA_MSG_RESET, tok, 1, 1e9, &r) == 0 && r.status == EHA_PST_BAD_VALUE);
    /* one WRITE steps the lock-step plant once; its duplicate and an older one never */
    CHECK(ask(a, EHA_MSG_READ, tok, 0, 0, &r) == 0 && r.status == EHA_PST_OK && r.sample == 0);
    CHECK(r.token == tok);
    ask(a, EHA_MSG_WRITE, tok, 1, 1.0, &r);
    ask(a, EHA_MSG_WRITE, tok, 1, 1.0, &r);
    ask(a, EHA_MSG_WRITE, tok, 0, 1.0, &r);
    CHECK(ask(a, EHA_MSG_READ, tok, 1, 0, &r) == 0 && r.sample == 1);
    CHECK(r.time == 0.005);
    /* from the owner's address without its token: counted, never answered or applied */
    CHECK(ask(a, EHA_MSG_READ, tok + 1, 2, 0, &r) == -1);
    ask(a, EHA_MSG_WRITE, tok ^ 0x5a5a, 2, 9.0, &r);
    CHECK(ask(a, EHA_MSG_CLOSE, tok - 1, 3, 0, &r) == -1);
    CHECK(ask(a, EHA_MSG_OPEN, 0, 14, 50, &r) == -1); /* a forged re-open */
    /* a command far beyond the seq window is refused: it cannot mask the owner's next ones */
    CHECK(ask(a, EHA_MSG_RESET, tok, 1ULL << 63, 40, &r) == 0 && r.status == EHA_PST_BAD_SEQ);
    ask(a, EHA_MSG_WRITE, tok, 1ULL << 63, 10.0, &r);
    ask(a, EHA_MSG_WRITE, tok, 2, 0.5, &r); /* the owner's next command still applies */
    CHECK(ask(a, EHA_MSG_READ, tok, 4, 0, &r) == 0 && r.sample == 2);
    CHECK(eha_hil_command(&S.hil) == 0.5);
    /* SAFE applies at once and is acknowledged with the command held */
    CHECK(ask(a, EHA_MSG_SAFE, tok, 3, 0.0, &r) == 0 && r.status == EHA_PST_OK && r.value == 0.0);
    CHECK(r.type == (EHA_MSG_SAFE | EHA_PROTO_REPLY) && r.token == tok);
    CHECK(ask(a, EHA_MSG_SAFE, tok, 3, 0.0, &r) == 0 && r.status == EHA_PST_BAD_SEQ);
    CHECK(ask(a, EHA_MSG_CLOSE, tok, 4, 0, &r) == 0 && r.status == EHA_PST_OK);
    CHECK(ask(a, EHA_MSG_READ, tok, 5, 0, &r) == 0 && r.status == EHA_PST_NO_SESSION);
    CHECK(ask(b, EHA_MSG_OPEN, 0, 2, 60, &r) == 0 && r.status == EHA_PST_OK && r.token != tok);
    server_stop(&S);
    CHECK(S.hil.stats.malformed == 3);
    CHECK(S.hil.stats.duplicates == 3);
    CHECK(S.hil.stats.samples == 2);
    CHECK(S.hil.stats.refused >= 4);
    CHECK(S.hil.stats.forged == 4);
    CHECK(S.hil.stats.bad_seq == 2);
    CHECK(S.hil.stats.safe_acks == 1);
    close(a);
    close(b);
}

/* The server's own watchdog: a silent owner's valve goes to the safe command, not the last one. */
static void test_owner_timeout_nulls_the_valve(void)
{
    server_start(&S, 0, 0.002);
    CHECK(eha_hil_configure(&S.hil, 0.2, 0, 0.25) == EHA_OK);
    const int a = raw_socket(S.hil.port);
    eha_msg_t r;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 7, 50, &r) == 0 && r.status == EHA_PST_OK);
    const uint64_t tok = r.token;
    CHECK(eha_hil_command(&S.hil) == 0.25); /* a session starts at the null */
    ask(a, EHA_MSG_WRITE, tok, 1, -1.64, &r);
    for (int i = 0; i < 200 && eha_hil_command(&S.hil) != -1.64; ++i) {
        nap();
    }
    CHECK(eha_hil_command(&S.hil) == -1.64);
    for (int i = 0; i < 4000 && S.hil.stats.owner_timeouts == 0; ++i) { /* silent: 0.2 s */
        nap();
    }
    CHECK(S.hil.stats.owner_timeouts == 1);
    CHECK(eha_hil_command(&S.hil) == 0.25);
    CHECK(S.hil.stats.last_timeout_s > 0.0);
    /* the stalled owner comes back: told the session expired, and what the valve holds */
    CHECK(ask(a, EHA_MSG_SAFE, tok, 2, 0.25, &r) == 0 && r.status == EHA_PST_EXPIRED);
    CHECK(r.value == 0.25 && r.token == tok);
    CHECK(ask(a, EHA_MSG_READ, tok + 9, 3, 0, &r) == 0 && r.status == EHA_PST_NO_SESSION);
    server_stop(&S);
    close(a);
}

/* With a shared key, datagrams without its MAC are dropped unanswered, keyed ones served. */
static void test_shared_key(void)
{
    static const unsigned char key[] = "0123456789abcdef0123456789abcdef";
    server_start(&S, 1, 0.005);
    CHECK(eha_hil_set_key(&S.hil, key, 32) == EHA_OK);
    static unsigned char huge[EHA_KEY_MAX + 1];
    CHECK(eha_hil_set_key(&S.hil, huge, sizeof(huge)) == EHA_ERR_VALUE);
    CHECK(eha_hil_set_key(&S.hil, key, 32) == EHA_OK);
    const int a = raw_socket(S.hil.port);
    eha_msg_t r;
    ASK_KEY = NULL;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 1, 50, &r) == -1); /* no MAC: no answer */
    ASK_KEY = key;
    ASK_KEY_LEN = 32;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 2, 50, &r) == 0 && r.status == EHA_PST_OK);
    const uint64_t tok = r.token;
    ASK_KEY_LEN = 31; /* the token but another key: still nothing */
    CHECK(ask(a, EHA_MSG_READ, tok, 1, 0, &r) == -1);
    ASK_KEY_LEN = 32;
    CHECK(ask(a, EHA_MSG_READ, tok, 2, 0, &r) == 0 && r.status == EHA_PST_OK);
    ASK_KEY = NULL;
    ASK_KEY_LEN = 0;
    server_stop(&S);
    CHECK(S.hil.stats.unauthenticated == 2);
    close(a);
}

/* Send these exact bytes (a recorded datagram) from fd. */
static void resend(int fd, const unsigned char *buf)
{
    send(fd, buf, EHA_PROTO_SIZE, 0);
}

/* A shared key stops forgery, not replay: a recorded READ or WRITE of the owner, sent again
 * from its address after it went silent, must not keep its session (and valve) alive. */
static void test_replays_cannot_hold_a_session(void)
{
    static const unsigned char key[] = "0123456789abcdef0123456789abcdef";
    server_start(&S, 0, 0.002);
    CHECK(eha_hil_configure(&S.hil, 0.2, 0, 0.0) == EHA_OK);
    CHECK(eha_hil_set_key(&S.hil, key, 32) == EHA_OK);
    ASK_KEY = key;
    ASK_KEY_LEN = 32;
    const int a = raw_socket(S.hil.port);
    eha_msg_t r;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 41, 50, &r) == 0 && r.status == EHA_PST_OK);
    const uint64_t tok = r.token;
    CHECK(ask(a, EHA_MSG_READ, tok, 7, 0, &r) == 0 && r.status == EHA_PST_OK);
    ask(a, EHA_MSG_WRITE, tok, 8, 1.5, &r);
    /* what an eavesdropper recorded: that READ and that WRITE, with their valid MACs */
    unsigned char rec_read[EHA_PROTO_SIZE], rec_write[EHA_PROTO_SIZE];
    const eha_msg_t mr = { EHA_MSG_READ, tok, 0, 7, 0, 0.0, 0 };
    const eha_msg_t mw = { EHA_MSG_WRITE, tok, 0, 8, 0, 1.5, 0 };
    eha_proto_encode(&mr, key, 32, rec_read);
    eha_proto_encode(&mw, key, 32, rec_write);
    for (int i = 0; i < 200 && eha_hil_command(&S.hil) != 1.5; ++i) {
        nap();
    }
    CHECK(eha_hil_command(&S.hil) == 1.5);
    /* the owner is silent from here on; the replayer sends for 3 owner timeouts */
    struct timespec t0, t;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    double dt = 0.0;
    while (dt < 0.6) {
        resend(a, rec_read);
        resend(a, rec_write);
        for (int i = 0; i < 40; ++i) {
            nap(); /* 20 ms */
        }
        clock_gettime(CLOCK_MONOTONIC, &t);
        dt = (double)(t.tv_sec - t0.tv_sec) + 1e-9 * (double)(t.tv_nsec - t0.tv_nsec);
    }
    CHECK(S.hil.stats.owner_timeouts == 1); /* the valve amplifier's watchdog still tripped */
    CHECK(eha_hil_command(&S.hil) == 0.0);
    CHECK(S.hil.stats.replayed >= 1);
    server_stop(&S);
    ASK_KEY = NULL;
    ASK_KEY_LEN = 0;
    close(a);
}

/* An OPEN whose reply was lost is sent again with the same nonce: it gets the same session
 * (the plant is not reset twice).  An OPEN nonce of an earlier session is a replay: dropped. */
static void test_open_retries_and_replays(void)
{
    server_start(&S, 1, 0.005);
    const int a = raw_socket(S.hil.port), b = raw_socket(S.hil.port);
    eha_msg_t r;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 51, 50, &r) == 0 && r.status == EHA_PST_OK);
    const uint64_t tok = r.token;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 51, 50, &r) == 0 && r.status == EHA_PST_OK && r.token == tok);
    CHECK(S.hil.stats.sessions == 1 && S.hil.stats.resets == 1);
    CHECK(ask(a, EHA_MSG_CLOSE, tok, 1, 0, &r) == 0 && r.status == EHA_PST_OK);
    /* the recorded OPEN, replayed once the server is free: no session, no reply */
    CHECK(ask(b, EHA_MSG_OPEN, 0, 51, 120, &r) == -1);
    CHECK(ask(a, EHA_MSG_OPEN, 0, 51, 120, &r) == -1);
    CHECK(S.hil.stats.sessions == 1 && S.hil.stats.resets == 1 && S.hil.stats.replayed == 2);
    CHECK(ask(b, EHA_MSG_OPEN, 0, 52, 60, &r) == 0 && r.status == EHA_PST_OK); /* a new one */
    server_stop(&S);
    close(a);
    close(b);
}

/* The server holds the CPU-latency request while it serves, as the loop does (where this
 * process may: the same test as the request's own open). */
static void test_server_holds_the_cpu_latency_request(void)
{
    const int fd = open("/dev/cpu_dma_latency", O_WRONLY);
    const int may = fd >= 0;
    if (fd >= 0) {
        close(fd);
    }
    server_start(&S, 0, 0.002);
    const int a = raw_socket(S.hil.port);
    eha_msg_t r;
    CHECK(ask(a, EHA_MSG_OPEN, 0, 61, 50, &r) == 0 && r.status == EHA_PST_OK); /* it serves */
    eha_hil_request_stop(&S.hil);
    pthread_join(S.th, NULL);
    CHECK(eha_hil_sched(&S.hil)->cpu_latency == may);
    eha_hil_close(&S.hil);
    close(a);
    printf("test_rt_hil: CPU-latency request %s\n", may ? "held" : "not permitted here");
}

static eha_controller_t CTL;
static eha_io_udp_t UDP;
static eha_rt_loop_t LOOP;
static double REF[N];

static void test_lockstep_equals_batch(void)
{
    server_start(&S, 1, 0.005);
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc, 0.002);
    rc.read_timeout = 0.0015;
    /* the server thread runs at normal priority and a loaded machine may starve it for a while:
     * the watchdog is not what is tested here (1 s) */
    rc.watchdog = 500;
    for (int k = 0; k < N; ++k) {
        REF[k] = k < 20 ? 40 : 45;
    }
    CHECK(eha_controller_init(&CTL, &cc) == EHA_OK);
    CHECK(eha_io_udp_init(&UDP, "127.0.0.1", S.hil.port, 1.0) == EHA_OK);
    eha_rt_log_t log;
    CHECK(eha_rt_log_open(&log, "test_rt_hil_log.csv", 1024, 0.1) == EHA_OK);
    CHECK(eha_rt_init(&LOOP, &rc, &CTL, eha_io_udp_interface(&UDP), REF, N, &log) == EHA_OK);
    CHECK(eha_rt_run(&LOOP) == EHA_STOP_END);
    CHECK(eha_rt_log_close(&log) == 0);
    server_stop(&S);
    /* Every sample that got its reading matches the batch runner on the same plant. */
    eha_plant_linear_t p;
    eha_controller_t c;
    CHECK(eha_plant_linear_init(&p, 3, PHI, GAM, PSI, -10, 10, 0, 0.02, 0, 3) == EHA_OK);
    plant_reset(&p, REF[0]);
    CHECK(eha_controller_init(&c, &cc) == EHA_OK);
    eha_controller_reset(&c, REF[0], REF[0]);
    static double y[N], u[N];
    eha_log_t lg = { y, NULL, u, NULL, NULL, NULL, NULL };
    const eha_plant_t pi = eha_plant_linear_interface(&p);
    CHECK(eha_run(&c, &pi, REF, N, &lg) == EHA_OK);
    FILE *f = fopen("test_rt_hil_log.csv", "r");
    char line[512];
    int rows = 0, same = 1;
    CHECK(f && fgets(line, sizeof(line), f));
    while (f && fgets(line, sizeof(line), f)) {
        long k;
        double t, rr, yy, uu;
        if (sscanf(line, "%ld,%lf,%lf,%lf,%lf", &k, &t, &rr, &yy, &uu) == 5 && k < N) {
            same &= (yy == y[k] && uu == u[k]) ||
                    LOOP.stats.lost + LOOP.stats.stale + LOOP.stats.skipped > 0;
            ++rows;
        }
    }
    if (f) {
        fclose(f);
    }
    remove("test_rt_hil_log.csv");
    CHECK(rows == N);
    CHECK(same);
    CHECK(LOOP.stats.safe_confirmed && LOOP.stats.safe_status == EHA_IO_OK);
    CHECK(strcmp(LOOP.stats.confirmed_by, EHA_IO_CONFIRMS_ACK) == 0);
    CHECK(S.hil.stats.sessions == 1);
}

static int LOOP_DONE; /* atomic: the loop thread has returned */

/* A reference long enough (20 s at 2 ms) that the run cannot reach its end before a starved
 * main thread gets round to stopping the server: the run must end on the fault. */
#define N_LONG 10000
static double REF_LONG[N_LONG];

static void *run_loop(void *arg)
{
    eha_rt_run(arg);
    __atomic_store_n(&LOOP_DONE, 1, __ATOMIC_RELEASE);
    return NULL;
}

static void test_server_gone_goes_safe(void)
{
    /* Free-running server; it stops mid-run: the loop latches a fault (the host
     * reports the closed port, or the watchdog runs out) and still ends safe. */
    server_start(&S, 0, 0.002);
    eha_controller_config_t cc;
    eha_rt_config_t rc;
    pid_config(&cc);
    rt_config(&rc, 0.002);
    rc.watchdog = 25; /* 50 ms: a loaded machine's hiccups are not what is tested */
    rc.stall_limit = 1.0;
    for (int k = 0; k < N_LONG; ++k) {
        REF_LONG[k] = 40;
    }
    CHECK(eha_controller_init(&CTL, &cc) == EHA_OK);
    CHECK(eha_io_udp_init(&UDP, "127.0.0.1", S.hil.port, 1.0) == EHA_OK);
    CHECK(eha_rt_init(&LOOP, &rc, &CTL, eha_io_udp_interface(&UDP), REF_LONG, N_LONG, NULL) ==
          EHA_OK);
    /* stop the server after a few samples, from this thread, while the loop runs in another */
    pthread_t th;
    LOOP_DONE = 0;
    CHECK(pthread_create(&th, NULL, run_loop, &LOOP) == 0);
    for (int i = 0;
         i < 20000 && eha_rt_progress(&LOOP) < 20 && !__atomic_load_n(&LOOP_DONE, __ATOMIC_ACQUIRE);
         ++i) {
        nap();
    }
    server_stop(&S);
    pthread_join(th, NULL);
    CHECK(LOOP.stats.stop == EHA_STOP_FAULT);
    CHECK(LOOP.stats.fault.cause == EHA_FAULT_IO || LOOP.stats.fault.cause == EHA_FAULT_WATCHDOG);
    CHECK(LOOP.stats.u_last == 0.0);
    CHECK(!LOOP.stats.safe_confirmed); /* nobody acknowledged it: the server is gone */
    /* why, and why the fault: two messages, neither overwrites the other */
    CHECK(LOOP.stats.safe_error[0] != '\0' && LOOP.stats.confirmed_by[0] == '\0');
    CHECK(LOOP.stats.fault.cause != EHA_FAULT_IO ||
          (LOOP.stats.io_error[0] && strcmp(LOOP.stats.io_error, LOOP.stats.safe_error) != 0));
}

static void test_udp_bad_input(void)
{
    eha_io_udp_t d;
    CHECK(eha_io_udp_init(&d, "127.0.0.1", 0, 1.0) == EHA_ERR_VALUE);
    CHECK(strstr(d.err, "out of range") != NULL);
    CHECK(eha_io_udp_init(&d, "127.0.0.1", 70000, 1.0) == EHA_ERR_VALUE);
    /* nothing listens: a clear error, quickly */
    const int fd = raw_socket(9);
    struct sockaddr_in a;
    socklen_t al = sizeof(a);
    const int probe = socket(AF_INET, SOCK_DGRAM, 0);
    memset(&a, 0, sizeof(a));
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    bind(probe, (struct sockaddr *)&a, sizeof(a));
    getsockname(probe, (struct sockaddr *)&a, &al);
    close(probe);
    close(fd);
    CHECK(eha_io_udp_init(&d, "127.0.0.1", ntohs(a.sin_port), 0.3) == EHA_OK);
    eha_io_t io = eha_io_udp_interface(&d);
    double y;
    CHECK(io.open(io.self, 40, &y) == EHA_IO_ERROR);
    CHECK(strlen(io.error(io.self)) > 0);
    io.close(io.self);
    CHECK(eha_io_udp_init(&d, "no-such-host.invalid", 5555, 0.3) == EHA_OK);
    io = eha_io_udp_interface(&d);
    CHECK(io.open(io.self, 40, &y) == EHA_IO_ERROR);
    CHECK(strstr(io.error(io.self), "resolve") != NULL);
    io.close(io.self);
}

static void test_comedi_boundary(void)
{
    eha_comedi_config_t cfg;
    eha_comedi_config_default(&cfg, "/dev/comedi_not_here");
    eha_io_comedi_t d;
    const eha_status_t st = eha_io_comedi_init(&d, &cfg);
    if (!eha_io_comedi_available()) {
        CHECK(st == EHA_ERR_ARG && strstr(d.err, "without comedilib") != NULL);
        printf("test_rt_hil: comedilib not built in: only the missing-library path checked\n");
        return;
    }
    CHECK(st == EHA_OK);
    eha_io_t io = eha_io_comedi_interface(&d);
    double y;
    CHECK(io.open(io.self, 40, &y) == EHA_IO_ERROR);
    CHECK(strstr(io.error(io.self), "/dev/comedi_not_here") != NULL);
    io.close(io.self);
    cfg.mm_per_volt = 0.0;
    CHECK(eha_io_comedi_init(&d, &cfg) == EHA_ERR_VALUE);
}

int main(void)
{
    test_sha256_hmac_vectors();
    test_proto();
    test_sessions_and_bad_datagrams();
    test_owner_timeout_nulls_the_valve();
    test_shared_key();
    test_replays_cannot_hold_a_session();
    test_open_retries_and_replays();
    test_server_holds_the_cpu_latency_request();
    test_lockstep_equals_batch();
    test_server_gone_goes_safe();
    test_udp_bad_input();
    test_comedi_boundary();
    return check_report("test_rt_hil");
}
