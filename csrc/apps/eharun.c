/*
 * eharun: the real-time loop as a standalone program, for a Linux computer
 * next to the rig (no Python needed).
 *
 *   eharun CONFIG [--out DIR] [--profile rig|desktop] [--key FILE]
 *
 * --profile rig (the default) keeps CONFIG's deadlines and warns when the
 * machine's measured wake-up latency breaks them; --profile desktop loosens
 * the read deadline, the stall limit and the watchdog to that latency
 * (eha_rt_desktop_settings, the same sizing as `ehatrack run --profile
 * desktop`), for HIL simulation on an ordinary PC, and says so on the console
 * and in rt_summary.json.  --key FILE is the HIL server's shared key
 * (io = udp:..., the rules of eha_key_read: a regular file of 16 to 256
 * bytes, one trailing newline dropped); without one, a server beyond loopback
 * gets a warning, as in `ehatrack run`.
 *
 * CONFIG is plain text, one "key = value" per line (# starts a comment,
 * arrays are numbers separated by spaces or commas), as written by
 * `ehatrack run SPEC --io ... --export-rt CONFIG`:
 *
 *   io = udp:HOST:PORT | comedi:DEVICE | sim:twin
 *   ref = FILE                      reference, one position (mm) per line,
 *                                   relative to CONFIG's folder
 *   the fields of eha_rt_config_t (eha/rt/config.h: ts, read_timeout,
 *   watchdog, y_lo, ..., with the ranges `ehatrack schema rig` shows),
 *   the fields of eha_controller_config_t (kind, n, phi, ..., u_fault),
 *   comedi.<field> (eha_comedi_config_t) and twin.<field> (eha_twin_params_t).
 *
 * Every safety setting must be given (no default stands in for a forgotten
 * watchdog or stroke guard), each key once; numbers must lie in their ranges
 * and fit their C types; arrays must have the length their sizes say; ts
 * must be the twin's (sim:twin) or the compiled-in controller's; every
 * reference sample must lie within the stroke guard [y_min, y_max]; the safe
 * command within the valve's null band unless safe_open = 1.  CONFIG and the
 * reference must be regular files (not a FIFO or a device), and no line may
 * be longer than the buffer that reads it.
 *
 * Built with -DEHA_SPEC_HEADER=... -DEHA_SPEC_SYMBOL=... (a header from
 * `ehatrack export`), the controller is compiled in and CONFIG must not
 * repeat its fields.
 *
 * Writes DIR/rt_log.csv (streamed; its last row is the final safe write) and
 * DIR/rt_summary.json (atomically).  Before the first sample it measures the
 * machine's wake-up latency for a second (as cyclictest does) and reports it.
 * Exit status: 0 the run ended without a fault, 3 it ended on a fault,
 * 4 the safe command was not confirmed by the plant side (before any other
 * status), 2 bad input or the plant could not be opened, 128 + signal when
 * stopped by SIGINT or SIGTERM (the safe command written in every case; a
 * second signal skips the safe ramp).  SIGUSR1 is an external e-stop: a
 * latched fault.
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include "eha/control/controller.h"
#include "eha/fields.h"
#include "eha/plant/twin.h"
#include "eha/rt/auth.h"
#include "eha/rt/config.h"
#include "eha/rt/file.h"
#include "eha/rt/io_comedi.h"
#include "eha/rt/io_sim.h"
#include "eha/rt/io_udp.h"
#include "eha/rt/loop.h"

#ifdef EHA_SPEC_HEADER
#include EHA_SPEC_HEADER
#endif

#define MAX_REF 20000000UL
/** Largest configuration read, bytes (a configuration is a few kB). */
#define MAX_CONFIG_BYTES (1L << 20)
/** Longest line of the reference (a number and a comment). */
#define REF_LINE 256

/* The configuration's keys: eha_rt_config_t (declared once in eha/rt/config.h, with the ranges
 * and units the rig file's schema shows), eha_comedi_config_t (io_comedi.h), and, until they
 * are declared the same way, the controller's and the twin's fields below: their ranges are
 * their C types' (eha_controller_init and eha_twin_init check the values), except for the
 * limits and sizes, which eharun needs before it can check anything else. */
#define REQ EHA_FIELD_REQUIRED
#define CF(name, kind, count, lo, hi, flags)                                                       \
    { #name,                                                                                       \
      EHA_FIELD_##kind,                                                                            \
      offsetof(eha_controller_config_t, name),                                                     \
      count,                                                                                       \
      lo,                                                                                          \
      hi,                                                                                          \
      flags,                                                                                       \
      NAN,                                                                                         \
      "",                                                                                          \
      "",                                                                                          \
      "",                                                                                          \
      1.0,                                                                                         \
      "",                                                                                          \
      "" }
#define CA(name, kind, count, flags) CF(name, kind, count, -INFINITY, INFINITY, flags)
#define TF(name, kind)                                                                             \
    { #name,                                                                                       \
      EHA_FIELD_##kind,                                                                            \
      offsetof(eha_twin_params_t, name),                                                           \
      1,                                                                                           \
      -INFINITY,                                                                                   \
      INFINITY,                                                                                    \
      REQ,                                                                                         \
      NAN,                                                                                         \
      "",                                                                                          \
      "",                                                                                          \
      "",                                                                                          \
      1.0,                                                                                         \
      "",                                                                                          \
      "" }
#define TU(name)                                                                                   \
    { #name,                                                                                       \
      EHA_FIELD_U64,                                                                               \
      offsetof(eha_twin_params_t, name),                                                           \
      1,                                                                                           \
      0,                                                                                           \
      1.8446744073709552e19,                                                                       \
      REQ,                                                                                         \
      NAN,                                                                                         \
      "",                                                                                          \
      "",                                                                                          \
      "",                                                                                          \
      1.0,                                                                                         \
      "",                                                                                          \
      "" }

static const eha_field_t CTL_FIELDS[] = {
    CF(kind, INT, 1, 0, 1, REQ),
    CF(n, INT, 1, 0, EHA_MAX_ORDER, REQ),
    CA(phi, DOUBLE, EHA_MAX_ORDER *EHA_MAX_ORDER, 0),
    CA(gamma, DOUBLE, EHA_MAX_ORDER, 0),
    CA(psi, DOUBLE, EHA_MAX_ORDER, 0),
    CA(obs_gain, DOUBLE, EHA_MAX_ORDER, 0),
    CA(x_eq, DOUBLE, EHA_MAX_ORDER, 0),
    CA(u_eq, DOUBLE, 1, REQ),
    CA(k, DOUBLE, EHA_MAX_ORDER, 0),
    CA(c, DOUBLE, EHA_MAX_ORDER, 0),
    CA(phi_cl, DOUBLE, EHA_MAX_ORDER *EHA_MAX_ORDER, 0),
    CA(k_sw, DOUBLE, 1, 0),
    CF(switch_mode, INT, 1, 0, 3, 0),
    CA(phi_bl, DOUBLE, 1, 0),
    CF(ff_nb, INT, 1, 0, EHA_MAX_FF_COEFS, REQ),
    CF(ff_na, INT, 1, 0, EHA_MAX_FF_COEFS, REQ),
    CF(ff_preview, INT, 1, 0, EHA_MAX_PREVIEW, REQ),
    CA(ff_b, DOUBLE, EHA_MAX_FF_COEFS, 0),
    CA(ff_a, DOUBLE, EHA_MAX_FF_COEFS, 0),
    CA(obs_dist, INT, 1, 0),
    CA(comp_db, DOUBLE, 1, 0),
    CA(comp_db_width, DOUBLE, 1, 0),
    CA(comp_fc, DOUBLE, 1, 0),
    CA(comp_v_width, DOUBLE, 1, 0),
    CA(ilc_gain, DOUBLE, 1, 0),
    CA(ilc_q, DOUBLE, 1, 0),
    CA(kp, DOUBLE, 1, REQ),
    CA(ki, DOUBLE, 1, REQ),
    CA(kd, DOUBLE, 1, REQ),
    CA(alpha, DOUBLE, 1, REQ),
    CF(u_min, DOUBLE, 1, -10.0, 10.0, REQ),
    CF(u_max, DOUBLE, 1, -10.0, 10.0, REQ),
    CF(du_max, DOUBLE, 1, 0.0, INFINITY, REQ),
    CF(y_min, DOUBLE, 1, -1e5, 1e5, REQ), /* a finite stroke guard */
    CF(y_max, DOUBLE, 1, -1e5, 1e5, REQ),
    CF(u_fault, DOUBLE, 1, -10.0, 10.0, REQ),
    CF(sched_on, INT, 1, 0, 1, 0),
    CA(k_hold, DOUBLE, EHA_MAX_ORDER, 0),
    CA(m_hold, DOUBLE, EHA_MAX_ORDER, 0),
    CF(sched_settle, INT, 1, 0, 1e9, 0),
    CF(sched_ramp, INT, 1, 1, 1e9, 0),
    CA(sched_eps, DOUBLE, 1, 0),
    CF(valve_on, INT, 1, 0, 1, 0),
    CA(valve_edge, DOUBLE, 1, 0),
    CA(valve_edge_max, DOUBLE, 1, 0),
    CF(valve_ramp, INT, 1, 1, 1e9, 0),
    CF(valve_tail, INT, 1, 1, 1e9, 0),
    CA(valve_rate_edge, DOUBLE, 1, 0),
    CA(valve_rate_gain, DOUBLE, 1, 0),
    CA(valve_margin, DOUBLE, 1, 0),
};

#ifndef EHA_SPEC_HEADER
/* Arrays whose length another field gives ("k = 0.61" with n = 3 is refused). */
static const struct {
    const char *array, *length;
    int square;
} LENGTHS[] = {
    { "phi", "n", 1 },      { "gamma", "n", 0 },    { "psi", "n", 0 }, { "obs_gain", "n", 0 },
    { "x_eq", "n", 0 },     { "k", "n", 0 },        { "c", "n", 0 },   { "phi_cl", "n", 1 },
    { "ff_b", "ff_nb", 0 }, { "ff_a", "ff_na", 0 },
};
/* Fields a state-feedback controller (kind = 0) needs besides the always-required ones. */
static const char *const STATE_FIELDS[] = { "k_sw", "switch_mode", "phi_bl" };
#endif

static const eha_field_t TWIN_FIELDS[] = {
    TF(ts, DOUBLE),     TF(tau_d, DOUBLE),     TF(n_sub, INT),     TF(w_v, DOUBLE),
    TF(zeta_v, DOUBLE), TF(overlap, DOUBLE),   TF(q_n, DOUBLE),    TF(dp_n, DOUBLE),
    TF(dp_tr, DOUBLE),  TF(g_v, DOUBLE),       TF(p_s, DOUBLE),    TF(p_t, DOUBLE),
    TF(a_a, DOUBLE),    TF(a_b, DOUBLE),       TF(stroke, DOUBLE), TF(v0_a, DOUBLE),
    TF(v0_b, DOUBLE),   TF(beta, DOUBLE),      TF(c_in, DOUBLE),   TF(c_ex, DOUBLE),
    TF(mass, DOUBLE),   TF(f_c, DOUBLE),       TF(f_s, DOUBLE),    TF(v_s, DOUBLE),
    TF(v_eps, DOUBLE),  TF(b_v, DOUBLE),       TF(f_load, DOUBLE), TF(k_es, DOUBLE),
    TF(c_es, DOUBLE),   TF(noise_std, DOUBLE), TF(quant, DOUBLE),  TU(seed),
};

#define NF(a)            (sizeof(a) / sizeof((a)[0]))
#define MAX_GROUP_FIELDS 64

typedef struct {
    eha_controller_config_t ctl;
    eha_rt_config_t rt;
    eha_comedi_config_t comedi;
    eha_twin_params_t twin;
    char io[160];
    char ref[512];
    int io_line, ref_line;
} app_config_t;

/* One group of keys: its prefix, descriptors, struct and the line each field was given on. */
typedef struct {
    const char *prefix;
    const eha_field_t *fields;
    size_t n;
    void *base;
    int line[MAX_GROUP_FIELDS];
    int count[MAX_GROUP_FIELDS];
} group_t;

enum { G_RT, G_CTL, G_COMEDI, G_TWIN, N_GROUPS };

static eha_rt_loop_t *g_loop; /* for the signal handler only */
static volatile sig_atomic_t g_signal;

static void on_signal(int sig)
{
    if (!g_loop) {
        return;
    }
    if (sig == SIGUSR1) {
        eha_rt_estop(g_loop);
        return;
    }
    g_signal = sig;
    eha_rt_request_stop(g_loop);
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t') {
        ++s;
    }
    char *e = s + strlen(s);
    while (e > s && (e[-1] == ' ' || e[-1] == '\t' || e[-1] == '\r' || e[-1] == '\n')) {
        *--e = '\0';
    }
    return s;
}

/* A message of the library names fields as {name}: here they are the keys themselves. */
static void say(const char *path, int line, const char *msg)
{
    fprintf(stderr, "eharun: %s", path);
    if (line > 0) {
        fprintf(stderr, ":%d", line);
    }
    fputs(": ", stderr);
    for (const char *p = msg; *p; ++p) {
        if (*p != '{' && *p != '}') {
            fputc(*p, stderr);
        }
    }
    fputc('\n', stderr);
}

/* Open a regular file only (file.h): a FIFO would block the open, /dev/zero would never end. */
static FILE *open_regular(const char *path, const char *what)
{
    char err[1200];
    const int fd = eha_rt_open_regular(path, what, err, sizeof(err));
    if (fd < 0) {
        fprintf(stderr, "eharun: %s\n", err);
        return NULL;
    }
    FILE *f = fdopen(fd, "r");
    if (!f) {
        close(fd);
    }
    return f;
}

/* One line into buf; 1 read, 0 end of file, -1 too long (the rest of it is not taken as
 * another line: a 300-character position would otherwise become two samples). */
static int read_line(FILE *f, char *buf, int size, long *bytes)
{
    if (!fgets(buf, size, f)) {
        return 0;
    }
    const size_t len = strlen(buf);
    *bytes += (long)len;
    if (len > 0 && buf[len - 1] != '\n' && !feof(f)) {
        return -1;
    }
    return 1;
}

static int find_key(group_t *g, const char *key, int *gi, int *fi)
{
    for (int i = 0; i < N_GROUPS; ++i) {
        const size_t pl = strlen(g[i].prefix);
        if (pl ? strncmp(key, g[i].prefix, pl) != 0 : strchr(key, '.') != NULL) {
            continue;
        }
        const eha_field_t *f = eha_field_find(g[i].fields, g[i].n, key + pl);
        if (f) {
            *gi = i;
            *fi = (int)(f - g[i].fields);
            return 0;
        }
    }
    return -1;
}

static int read_config(const char *path, app_config_t *cfg, group_t *g)
{
    FILE *f = open_regular(path, "config");
    if (!f) {
        return -1;
    }
    char buf[8192], err[512];
    int line = 0, rc = 0, got;
    long bytes = 0;
    while (rc == 0 && (got = read_line(f, buf, sizeof(buf), &bytes)) != 0) {
        ++line;
        if (got < 0) {
            fprintf(stderr, "eharun: %s:%d: the line is longer than %d characters\n", path, line,
                    (int)sizeof(buf) - 2);
            rc = -1;
            break;
        }
        if (bytes > MAX_CONFIG_BYTES) {
            fprintf(stderr, "eharun: %s: larger than %ld bytes: not a configuration\n", path,
                    MAX_CONFIG_BYTES);
            rc = -1;
            break;
        }
        char *hash = strchr(buf, '#');
        if (hash) {
            *hash = '\0';
        }
        char *s = trim(buf);
        if (!*s) {
            continue;
        }
        char *eq = strchr(s, '=');
        if (!eq) {
            fprintf(stderr, "eharun: %s:%d: expected key = value\n", path, line);
            rc = -1;
            break;
        }
        *eq = '\0';
        char *key = trim(s), *val = trim(eq + 1);
        if (strcmp(key, "io") == 0 || strcmp(key, "ref") == 0) {
            const int is_io = key[0] == 'i';
            int *seen = is_io ? &cfg->io_line : &cfg->ref_line;
            char *dst = is_io ? cfg->io : cfg->ref;
            const size_t cap = is_io ? sizeof(cfg->io) : sizeof(cfg->ref);
            if (*seen) {
                fprintf(stderr, "eharun: %s:%d: %s is given twice (first on line %d)\n", path, line,
                        key, *seen);
                rc = -1;
            } else if (!*val || strlen(val) >= cap) {
                fprintf(stderr, "eharun: %s:%d: %s is %s\n", path, line, key,
                        *val ? "too long" : "empty");
                rc = -1;
            } else {
                memcpy(dst, val, strlen(val) + 1);
                *seen = line;
            }
            continue;
        }
        int gi, fi;
        if (find_key(g, key, &gi, &fi) != 0) {
            fprintf(stderr, "eharun: %s:%d: unknown key %.80s\n", path, line, key);
            rc = -1;
            break;
        }
#ifdef EHA_SPEC_HEADER
        if (gi == G_CTL) {
            fprintf(stderr, "eharun: %s:%d: %s: this eharun has its controller compiled in\n", path,
                    line, key);
            rc = -1;
            break;
        }
#endif
        if (g[gi].line[fi]) {
            fprintf(stderr, "eharun: %s:%d: %s is given twice (first on line %d)\n", path, line,
                    key, g[gi].line[fi]);
            rc = -1;
            break;
        }
        if (eha_field_parse(&g[gi].fields[fi], g[gi].base, val, &g[gi].count[fi], err,
                            sizeof(err)) != 0) {
            say(path, line, err);
            rc = -1;
            break;
        }
        g[gi].line[fi] = line;
    }
    fclose(f);
    return rc;
}

#ifndef EHA_SPEC_HEADER
static int given(const group_t *g, const char *name)
{
    const eha_field_t *f = eha_field_find(g->fields, g->n, name);
    return f && g->line[f - g->fields];
}
#endif

/* Every required key given, arrays of the length their sizes say, the driver's own keys. */
static int check_config(const char *path, const app_config_t *cfg, const group_t *g)
{
    const int io_sim = strcmp(cfg->io, "sim:twin") == 0;
    for (int i = 0; i < N_GROUPS; ++i) {
#ifdef EHA_SPEC_HEADER
        if (i == G_CTL) {
            continue;
        }
#endif
        if ((i == G_TWIN && !io_sim) || i == G_COMEDI) {
            continue;
        }
        for (size_t j = 0; j < g[i].n; ++j) {
            if ((g[i].fields[j].flags & EHA_FIELD_REQUIRED) && !g[i].line[j]) {
                fprintf(stderr, "eharun: %s: missing key %s%s%s%s%s\n", path, g[i].prefix,
                        g[i].fields[j].name, g[i].fields[j].doc[0] ? " (" : "", g[i].fields[j].doc,
                        g[i].fields[j].doc[0] ? ")" : "");
                return -1;
            }
        }
    }
    if (!cfg->io_line || !cfg->ref_line) {
        fprintf(stderr, "eharun: %s: missing key %s\n", path, cfg->io_line ? "ref" : "io");
        return -1;
    }
#ifndef EHA_SPEC_HEADER
    const group_t *c = &g[G_CTL];
    if (cfg->ctl.kind == 0) {
        for (size_t j = 0; j < NF(STATE_FIELDS); ++j) {
            if (!given(c, STATE_FIELDS[j])) {
                fprintf(stderr,
                        "eharun: %s: missing key %s (a state-feedback controller needs it)\n", path,
                        STATE_FIELDS[j]);
                return -1;
            }
        }
    }
    for (size_t j = 0; j < NF(LENGTHS); ++j) {
        const eha_field_t *a = eha_field_find(c->fields, c->n, LENGTHS[j].array);
        const eha_field_t *l = eha_field_find(c->fields, c->n, LENGTHS[j].length);
        int len;
        memcpy(&len, (const char *)c->base + l->offset, sizeof(len));
        const int want = LENGTHS[j].square ? len * len : len;
        const int have = c->count[a - c->fields];
        if (have != want) {
            fprintf(stderr, "eharun: %s: %s has %d value%s; %s = %d needs %d%s\n", path, a->name,
                    have, have == 1 ? "" : "s", l->name, len, want,
                    LENGTHS[j].square ? " (row-major)" : "");
            return -1;
        }
    }
#endif
    return 0;
}

static double *read_ref(const char *path, uint64_t *n, double lo, double hi)
{
    FILE *f = open_regular(path, "reference");
    if (!f) {
        return NULL;
    }
    size_t cap = 4096, len = 0;
    double *r = malloc(cap * sizeof(double));
    char buf[REF_LINE];
    int line = 0, got;
    long bytes = 0;
    while (r && (got = read_line(f, buf, sizeof(buf), &bytes)) != 0) {
        ++line;
        if (got < 0) {
            fprintf(stderr, "eharun: %s:%d: the line is longer than %d characters\n", path, line,
                    REF_LINE - 2);
            free(r);
            r = NULL;
            break;
        }
        char *s = trim(buf);
        if (!*s || *s == '#') {
            continue;
        }
        char *end = NULL;
        const double v = strtod(s, &end);
        if (end == s || *trim(end) || !isfinite(v)) {
            fprintf(stderr, "eharun: %s:%d: not a finite position: %.40s\n", path, line, s);
            free(r);
            r = NULL;
            break;
        }
        if (!(v >= lo && v <= hi)) {
            fprintf(stderr,
                    "eharun: %s:%d: %.9g mm is outside the stroke guard [%.9g, %.9g] mm (y_min, "
                    "y_max)\n",
                    path, line, v, lo, hi);
            free(r);
            r = NULL;
            break;
        }
        if (len == cap) {
            double *g = cap < MAX_REF ? realloc(r, 2 * cap * sizeof(double)) : NULL;
            if (!g) {
                fprintf(stderr, "eharun: %s: reference too long (at most %lu samples)\n", path,
                        MAX_REF);
                free(r);
                r = NULL;
                break;
            }
            r = g;
            cap *= 2;
        }
        r[len++] = v;
    }
    fclose(f);
    if (r && len == 0) {
        fprintf(stderr, "eharun: %s: the reference is empty\n", path);
        free(r);
        r = NULL;
    }
    *n = len;
    return r;
}

static void json_double(FILE *f, double v)
{
    if (isfinite(v)) {
        fprintf(f, "%.9g", v);
    } else {
        fputs("null", f);
    }
}

/* A JSON string: quotes, backslashes and control characters escaped. */
static void json_string(FILE *f, const char *s)
{
    fputc('"', f);
    for (const unsigned char *p = (const unsigned char *)s; *p; ++p) {
        if (*p == '"' || *p == '\\') {
            fprintf(f, "\\%c", *p);
        } else if (*p < 0x20 || *p == 0x7f) {
            fprintf(f, "\\u%04x", *p);
        } else {
            fputc(*p, f);
        }
    }
    fputc('"', f);
}

/* What the run's summary says besides the loop's statistics. */
typedef struct {
    const char *profile;
    char profile_note[400];
    const eha_rt_latency_t *probe;
    int latency_exceeded; /**< eha_rt_latency_check(): 1 flagged, 0 within, -1 not checked */
    char latency_note[400];
} run_info_t;

static int write_summary(const char *dir, const eha_rt_loop_t *loop, const char *log_path,
                         const run_info_t *info)
{
    const eha_rt_latency_t *probe = info->probe;
    char tmp[1100], path[1100], err[1300];
    snprintf(path, sizeof(path), "%s/rt_summary.json", dir);
    snprintf(tmp, sizeof(tmp), "%s/.rt_summary.json.tmp", dir);
    const int fd = eha_rt_create_regular(tmp, "summary", err, sizeof(err));
    FILE *f = fd >= 0 ? fdopen(fd, "w") : NULL;
    if (!f) {
        fprintf(stderr, "eharun: %s\n", fd >= 0 ? "cannot write the summary" : err);
        if (fd >= 0) {
            close(fd);
        }
        return -1;
    }
    const eha_rt_stats_t *s = &loop->stats;
    fprintf(f, "{\n  \"timing\": {\"lateness_p50_us\": ");
    json_double(f, eha_rt_lateness_percentile(loop, 50));
    fprintf(f, ", \"lateness_p99_us\": ");
    json_double(f, eha_rt_lateness_percentile(loop, 99));
    fprintf(f, ", \"lateness_max_us\": ");
    json_double(f, s->lateness_max_us);
    fprintf(f, ", \"compute_max_us\": ");
    json_double(f, s->compute_max_us);
    fprintf(f, ", \"io_max_us\": ");
    json_double(f, s->io_max_us);
    fprintf(f,
            ", \"overruns\": %llu, \"lost\": %llu, \"stale\": %llu, \"predicted\": %llu, "
            "\"samples\": %llu, \"sched_fifo\": %s, \"memory_locked\": %s},\n",
            (unsigned long long)s->overruns, (unsigned long long)s->lost,
            (unsigned long long)s->stale, (unsigned long long)s->predicted,
            (unsigned long long)s->samples, s->sched.fifo ? "true" : "false",
            s->sched.locked ? "true" : "false");
    fprintf(f, "  \"faults\": [");
    if (s->fault.cause) {
        fprintf(f, "{\"cause\": ");
        json_string(f, eha_rt_fault_name(s->fault.cause));
        fprintf(f, ", \"sample\": %llu, \"time\": ", (unsigned long long)s->fault.sample);
        json_double(f, s->fault.time);
        fprintf(f, ", \"lateness_ms\": ");
        json_double(f, s->fault.lateness_us / 1e3);
        fprintf(f, ", \"missed\": %d", s->fault.misses);
        fprintf(f, "}");
    }
    fprintf(f, "],\n  \"stop\": ");
    json_string(f, eha_rt_stop_name(s->stop));
    fprintf(f, ",\n  \"safe_command\": ");
    json_double(f, loop->cfg.u_safe);
    fprintf(f, ",\n  \"safe_command_confirmed\": %s, \"safe_status\": %d, \"safe_ms\": ",
            s->safe_confirmed ? "true" : "false", s->safe_status);
    json_double(f, s->safe_us / 1e3);
    fprintf(f, ", \"confirmed_by\": ");
    json_string(f, s->confirmed_by);
    fprintf(f, ", \"safe_evidence\": ");
    json_string(f, s->safe_confirmed ? eha_io_confirms_words(s->confirmed_by) : "");
    fprintf(f, ", \"safe_error\": ");
    json_string(f, s->safe_error);
    fprintf(f, ",\n  \"profile\": ");
    json_string(f, info->profile);
    fprintf(f, ", \"profile_note\": ");
    json_string(f, info->profile_note);
    fprintf(f, ",\n  \"safety\": {\"read_timeout_ms\": ");
    json_double(f, loop->cfg.read_timeout * 1e3);
    fprintf(f, ", \"watchdog_samples\": %d, \"stall_limit_ms\": ", loop->cfg.watchdog);
    json_double(f, loop->cfg.stall_limit * 1e3);
    fprintf(f, ", \"safe_ramp_time_s\": ");
    json_double(f, loop->cfg.safe_ramp_time);
    fprintf(f, "}");
    fprintf(f, ",\n  \"latency_probe\": {\"seconds\": ");
    json_double(f, probe->seconds);
    fprintf(f, ", \"samples\": %llu, \"p50_us\": ", (unsigned long long)probe->samples);
    json_double(f, probe->p50_us);
    fprintf(f, ", \"p99_us\": ");
    json_double(f, probe->p99_us);
    fprintf(f, ", \"max_us\": ");
    json_double(f, probe->max_us);
    fprintf(f, ", \"sched_fifo\": %s, \"cpu_latency\": %s}", probe->fifo ? "true" : "false",
            probe->cpu_latency ? "true" : "false");
    fprintf(f, ",\n  \"latency_check\": {\"probe_p99_us\": ");
    json_double(f, probe->samples ? probe->p99_us : NAN);
    fprintf(f, ", \"run_p99_us\": ");
    json_double(f, eha_rt_lateness_percentile(loop, 99));
    fprintf(f, ", \"exceeded\": %s, \"note\": ",
            info->latency_exceeded < 0   ? "null"
            : info->latency_exceeded > 0 ? "true"
                                         : "false");
    json_string(f, info->latency_note);
    fprintf(f, "}");
    fprintf(f, ",\n  \"io_error\": ");
    json_string(f, s->io_error);
    fprintf(f, ",\n  \"log\": ");
    json_string(f, log_path);
    fprintf(f, ",\n  \"log_dropped\": %llu\n}\n", (unsigned long long)s->log_dropped);
    if (fclose(f) != 0) {
        return -1;
    }
    return rename(tmp, path);
}

static int usage(void)
{
    fprintf(stderr, "usage: eharun CONFIG [--out DIR] [--profile rig|desktop] [--key FILE]\n");
    return 2;
}

int main(int argc, char **argv)
{
    const char *conf = NULL, *out = ".", *profile = "rig", *key_path = NULL;
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            out = argv[++i];
        } else if (strcmp(argv[i], "--profile") == 0 && i + 1 < argc) {
            profile = argv[++i];
            if (strcmp(profile, "rig") != 0 && strcmp(profile, "desktop") != 0) {
                fprintf(stderr, "eharun: --profile must be rig or desktop, got %.40s\n", profile);
                return 2;
            }
        } else if (strcmp(argv[i], "--key") == 0 && i + 1 < argc) {
            key_path = argv[++i];
        } else if (argv[i][0] == '-') {
            return usage();
        } else if (!conf) {
            conf = argv[i];
        } else {
            return usage();
        }
    }
    if (!conf) {
        return usage();
    }
    static app_config_t cfg; /* large: keep it off the stack */
    memset(&cfg, 0, sizeof(cfg));
    eha_rt_config_default(&cfg.rt);
    eha_comedi_config_default(&cfg.comedi, NULL);
    size_t n_rt, n_cm;
    const eha_field_t *rt_fields = eha_rt_config_fields(&n_rt);
    const eha_field_t *cm_fields = eha_comedi_config_fields(&n_cm);
    static group_t groups[N_GROUPS];
    groups[G_RT] = (group_t){ "", rt_fields, n_rt, &cfg.rt, { 0 }, { 0 } };
    groups[G_CTL] = (group_t){ "", CTL_FIELDS, NF(CTL_FIELDS), &cfg.ctl, { 0 }, { 0 } };
    groups[G_COMEDI] = (group_t){ "comedi.", cm_fields, n_cm, &cfg.comedi, { 0 }, { 0 } };
    groups[G_TWIN] = (group_t){ "twin.", TWIN_FIELDS, NF(TWIN_FIELDS), &cfg.twin, { 0 }, { 0 } };
    if (read_config(conf, &cfg, groups) != 0 || check_config(conf, &cfg, groups) != 0) {
        return 2;
    }
#ifdef EHA_SPEC_HEADER
    cfg.ctl = EHA_SPEC_SYMBOL;
#endif
    char err[512];
    if (eha_rt_config_check(&cfg.rt, err, sizeof(err)) != 0) {
        say(conf, 0, err);
        return 2;
    }
#ifdef EHA_SPEC_HEADER
#define EHA_PASTE_(a, b) a##b
#define EHA_PASTE(a, b)  EHA_PASTE_(a, b)
    if (fabs(cfg.rt.ts - EHA_PASTE(EHA_SPEC_SYMBOL, _TS)) > 1e-9 * cfg.rt.ts) {
        fprintf(stderr, "eharun: %s: ts = %.9g s is not the compiled-in controller's (%.9g s)\n",
                conf, cfg.rt.ts, (double)EHA_PASTE(EHA_SPEC_SYMBOL, _TS));
        return 2;
    }
#endif
    if (strcmp(cfg.io, "sim:twin") == 0 && fabs(cfg.rt.ts - cfg.twin.ts) > 1e-9 * cfg.rt.ts) {
        fprintf(stderr,
                "eharun: %s: ts = %.9g s is not the plant's sample time (twin.ts = %.9g s)\n", conf,
                cfg.rt.ts, cfg.twin.ts);
        return 2;
    }
    if (cfg.rt.safe_open && !(fabs(cfg.rt.u_safe) <= cfg.rt.null_band)) {
        fprintf(
            stderr,
            "eharun: warning: the safe command u_safe = %.9g V is outside the valve's null band "
            "+-%.9g V (safe_open = 1): every way out leaves the valve open\n",
            cfg.rt.u_safe, cfg.rt.null_band);
    }
    struct stat st;
    if (stat(out, &st) != 0 || !S_ISDIR(st.st_mode)) {
        fprintf(stderr, "eharun: --out %s is not a folder\n", out);
        return 2;
    }
    char ref_path[1100];
    if (cfg.ref[0] == '/') {
        snprintf(ref_path, sizeof(ref_path), "%s", cfg.ref);
    } else {
        const char *slash = strrchr(conf, '/');
        const int dl = slash ? (int)(slash - conf) : 1;
        snprintf(ref_path, sizeof(ref_path), "%.*s/%s", dl, slash ? conf : ".", cfg.ref);
    }
    uint64_t n = 0;
    double *ref = read_ref(ref_path, &n, cfg.ctl.y_min, cfg.ctl.y_max);
    if (!ref) {
        return 2;
    }
    static eha_controller_t ctl;
    if (eha_controller_init(&ctl, &cfg.ctl) != EHA_OK) {
        fprintf(stderr, "eharun: %s: the controller's numbers are invalid\n", conf);
        return 2;
    }
    /* The driver named by io. */
    static eha_io_udp_t udp;
    static eha_io_comedi_t cm;
    static eha_twin_t twin;
    static eha_io_sim_t sim;
    eha_io_t io;
    if (strncmp(cfg.io, "udp:", 4) == 0) {
        char host[64];
        const char *colon = strrchr(cfg.io + 4, ':');
        char *end = NULL;
        errno = 0;
        const long port = colon ? strtol(colon + 1, &end, 10) : -1;
        const int hl = colon ? (int)(colon - (cfg.io + 4)) : 0;
        if (!colon || hl <= 0 || hl >= (int)sizeof(host) || !end || *end || end == colon + 1) {
            fprintf(stderr, "eharun: io = udp:HOST:PORT, got %s\n", cfg.io);
            return 2;
        }
        if (errno == ERANGE || port < 1 || port > 65535) { /* before the int: no wrap to 5555 */
            fprintf(stderr, "eharun: io = %s: the port must be an integer in 1..65535\n", cfg.io);
            return 2;
        }
        snprintf(host, sizeof(host), "%.*s", hl, cfg.io + 4);
        if (eha_io_udp_init(&udp, host, (int)port, 1.0) != EHA_OK) {
            fprintf(stderr, "eharun: %s\n", udp.err);
            return 2;
        }
        static unsigned char key[EHA_KEY_MAX];
        size_t key_len = 0;
        if (key_path) {
            char kerr[1200];
            const int kr = eha_key_read(key_path, key, &key_len, kerr, sizeof(kerr));
            if (kr < 0) {
                fprintf(stderr, "eharun: --key: %s\n", kerr);
                return 2;
            }
            if (kr > 0) {
                fprintf(stderr, "eharun: warning: --key: %s\n", kerr);
            }
        } else if (!eha_io_udp_loopback(host)) {
            fprintf(stderr,
                    "eharun: warning: %s is not this machine and no --key is set: anyone on that "
                    "network who reads the traffic can take the session (give both sides the "
                    "same --key FILE)\n",
                    host);
        }
        if (eha_io_udp_configure(&udp, key, key_len, 0.5, 0.02) != EHA_OK) {
            fprintf(stderr, "eharun: %s\n", udp.err);
            return 2;
        }
        memset(key, 0, sizeof(key));
        io = eha_io_udp_interface(&udp);
    } else if (key_path) {
        fprintf(stderr, "eharun: --key is for a HIL server (io = udp:HOST:PORT), not io = %s\n",
                cfg.io);
        return 2;
    } else if (strncmp(cfg.io, "comedi:", 7) == 0) {
        if (strlen(cfg.io + 7) >= sizeof(cfg.comedi.device)) {
            fprintf(stderr, "eharun: comedi device name too long\n");
            return 2;
        }
        memcpy(cfg.comedi.device, cfg.io + 7, strlen(cfg.io + 7) + 1);
        if (eha_io_comedi_init(&cm, &cfg.comedi) != EHA_OK) {
            fprintf(stderr, "eharun: %s\n", cm.err);
            return 2;
        }
        io = eha_io_comedi_interface(&cm);
    } else if (strcmp(cfg.io, "sim:twin") == 0) {
        if (eha_twin_init(&twin, &cfg.twin) != EHA_OK) {
            fprintf(stderr, "eharun: %s: the twin.* parameters are invalid\n", conf);
            return 2;
        }
        eha_io_sim_init(&sim, eha_twin_interface(&twin), (void (*)(void *, double))eha_twin_reset);
        io = eha_io_sim_interface(&sim);
    } else {
        fprintf(stderr, "eharun: io must be udp:HOST:PORT, comedi:DEVICE or sim:twin, got %s\n",
                cfg.io);
        return 2;
    }
    /* The machine's wake-up latency, measured as the loop will run (its priority), and the
     * profile applied to it before the loop's settings are bound. */
    eha_rt_latency_t probe;
    memset(&probe, 0, sizeof(probe));
    run_info_t info = { profile, "", &probe, -1, "" };
    const int paced = io.paced;
    if (eha_rt_probe_latency(1.0, 0.001, cfg.rt.priority, &probe) == 0) {
        printf("eharun: wake-up latency over %g s: p50 %.0f us, p99 %.0f us, max %.2f ms\n",
               probe.seconds, probe.p50_us, probe.p99_us, probe.max_us / 1e3);
        if (strcmp(profile, "desktop") == 0) {
            const eha_rt_config_t given = cfg.rt;
            eha_rt_desktop_settings(probe.p99_us, probe.max_us, &cfg.rt);
            snprintf(info.profile_note, sizeof(info.profile_note),
                     "desktop profile, for HIL simulation on an ordinary PC (not for a rig): read "
                     "due %.2f ms after each instant (config %.2f), a stall of the loop beyond "
                     "%.0f ms%s and %d samples of silence (config %d) are faults",
                     cfg.rt.read_timeout * 1e3, given.read_timeout * 1e3, cfg.rt.stall_limit * 1e3,
                     paced ? " (none: the plant waits for the loop)" : "", cfg.rt.watchdog,
                     given.watchdog);
            printf("eharun: note: %s\n", info.profile_note);
        } else {
            const double stall = eha_rt_stall_limit(&cfg.rt);
            snprintf(info.profile_note, sizeof(info.profile_note),
                     "rig profile (the configuration's hard deadlines)");
            if (!paced &&
                (probe.max_us * 1e-6 > stall || probe.p99_us * 1e-6 > cfg.rt.read_timeout)) {
                fprintf(stderr,
                        "eharun: warning: the wake-up latency reached p99 %.2f ms, max %.2f ms, "
                        "beyond the stall limit of %.0f ms or the read deadline of %.2f ms: "
                        "expect a stall or watchdog fault on this machine (for HIL simulation on "
                        "a PC: --profile desktop)\n",
                        probe.p99_us / 1e3, probe.max_us / 1e3, stall * 1e3,
                        cfg.rt.read_timeout * 1e3);
            }
        }
        fflush(stdout);
    } else if (strcmp(profile, "desktop") == 0) {
        fprintf(stderr, "eharun: --profile desktop: the wake-up latency could not be measured\n");
        return 2;
    }
    if (eha_rt_config_check(&cfg.rt, err, sizeof(err)) != 0) { /* loosened: still within */
        say(conf, 0, err);
        return 2;
    }
    char log_path[1100];
    snprintf(log_path, sizeof(log_path), "%s/rt_log.csv", out);
    static eha_rt_log_t log;
    if (eha_rt_log_open(&log, log_path, 1u << 15, 0.25) != EHA_OK) {
        fprintf(stderr, "eharun: %s\n", eha_rt_log_error(&log));
        return 2;
    }
    static eha_rt_loop_t loop;
    if (eha_rt_init(&loop, &cfg.rt, &ctl, io, ref, n, &log) != EHA_OK) {
        fprintf(stderr, "eharun: %s: invalid real-time settings\n", conf);
        eha_rt_log_close(&log);
        return 2;
    }
    g_loop = &loop;
    struct sigaction sa;
    memset(&sa, 0, sizeof(sa));
    sa.sa_handler = on_signal;
    sigemptyset(&sa.sa_mask);
    sigaction(SIGINT, &sa, NULL);
    sigaction(SIGTERM, &sa, NULL);
    sigaction(SIGUSR1, &sa, NULL);
    const int stop = eha_rt_run(&loop);
    const int log_rc = eha_rt_log_close(&log);
    free(ref);
    const eha_rt_stats_t *s = &loop.stats;
    if (stop == EHA_STOP_OPEN) {
        fprintf(stderr, "eharun: %s\n", s->io_error);
        return 2;
    }
    if (s->sched.note[0]) {
        fprintf(stderr, "eharun: warning: %s\n", s->sched.note);
    }
    /* The run against the machine measured before it (a sample or more of lateness to judge). */
    info.latency_exceeded = s->samples > 0
                                ? eha_rt_latency_check(probe.samples ? probe.p99_us : NAN,
                                                       eha_rt_lateness_percentile(&loop, 99),
                                                       info.latency_note, sizeof(info.latency_note))
                                : -1;
    if (info.latency_exceeded > 0) {
        fprintf(stderr, "eharun: warning: %s\n", info.latency_note);
    }
    if (write_summary(out, &loop, log_path, &info) != 0 || log_rc != 0) {
        fprintf(stderr, "eharun: warning: could not write every result into %s\n", out);
    }
    printf("%llu samples, lateness p50 %.0f us p99 %.0f us max %.0f us, compute max %.1f us, "
           "overruns %llu, lost %llu, stopped: %s",
           (unsigned long long)s->samples, eha_rt_lateness_percentile(&loop, 50),
           eha_rt_lateness_percentile(&loop, 99), s->lateness_max_us, s->compute_max_us,
           (unsigned long long)s->overruns, (unsigned long long)s->lost, eha_rt_stop_name(s->stop));
    if (s->fault.cause) {
        printf(" (fault %s at sample %llu, t = %.3f s; %s)", eha_rt_fault_name(s->fault.cause),
               (unsigned long long)s->fault.sample, s->fault.time,
               s->fault.cause == EHA_FAULT_STALL      ? "the loop's own process stalled"
               : s->fault.cause == EHA_FAULT_WATCHDOG ? "the link went silent, the loop on time"
                                                      : "see rt_summary.json");
        printf(" [loop lateness %.1f ms, %d readings missed]", s->fault.lateness_us / 1e3,
               s->fault.misses);
    }
    printf("\n");
    if (s->fault.cause == EHA_FAULT_IO && s->io_error[0]) {
        fprintf(stderr, "eharun: the I/O driver reported: %s\n", s->io_error);
    }
    if (s->safe_confirmed) {
        printf("eharun: safe command %g V %s (%.2f ms)\n", loop.cfg.u_safe,
               eha_io_confirms_words(s->confirmed_by), s->safe_us / 1e3);
    } else {
        fprintf(
            stderr,
            "eharun: SAFE STATE NOT CONFIRMED: the safe command %g V was not acknowledged (%s)\n",
            loop.cfg.u_safe, s->safe_error);
        return 4;
    }
    if (s->fault.cause) {
        return 3;
    }
    if (s->stop == EHA_STOP_REQUEST) {
        return 128 + (g_signal ? (int)g_signal : SIGINT);
    }
    return 0;
}
