/*
 * eharun: the real-time loop as a standalone program, for a Linux computer
 * next to the rig (no Python needed).
 *
 *   eharun CONFIG [--out DIR]
 *
 * CONFIG is plain text, one "key = value" per line (# starts a comment,
 * arrays are numbers separated by spaces or commas), as written by
 * `ehatrack run SPEC --io ... --write-config CONFIG`:
 *
 *   io = udp:HOST:PORT | comedi:DEVICE | sim:twin
 *   ref = FILE                      reference, one position (mm) per line,
 *                                   relative to CONFIG's folder
 *   the fields of eha_controller_config_t (kind, n, phi, ..., u_fault),
 *   the fields of eha_rt_config_t (ts, read_timeout, watchdog, y_lo, ...),
 *   comedi.<field> (eha_comedi_config_t) and twin.<field> (eha_twin_params_t).
 *
 * Built with -DEHA_SPEC_HEADER=... -DEHA_SPEC_SYMBOL=... (a header from
 * `ehatrack export`), the controller is compiled in and CONFIG must not
 * repeat its fields.
 *
 * Writes DIR/rt_log.csv (streamed) and DIR/rt_summary.json (atomically).
 * Exit status: 0 the run ended without a fault, 3 it ended on a fault,
 * 2 bad input or the plant could not be opened, 128 + signal when stopped
 * by SIGINT or SIGTERM (the safe command written in every case).  SIGUSR1
 * is an external e-stop: a latched fault.
 */
#define _POSIX_C_SOURCE 200809L

#include <errno.h>
#include <math.h>
#include <signal.h>
#include <stddef.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#include "eha/control/controller.h"
#include "eha/plant/twin.h"
#include "eha/rt/io_comedi.h"
#include "eha/rt/io_sim.h"
#include "eha/rt/io_udp.h"
#include "eha/rt/loop.h"

#ifdef EHA_SPEC_HEADER
#include EHA_SPEC_HEADER
#endif

#define MAX_REF 20000000UL

enum { T_INT, T_DBL, T_U64, T_STR };

typedef struct {
    const char *key;
    int type;
    size_t offset;
    int count; /* array length (doubles) or string size */
    int where; /* 0 controller, 1 rt, 2 comedi, 3 twin */
} field_t;

#define CF(name, type, count) { #name, type, offsetof(eha_controller_config_t, name), count, 0 }
#define RF(name, type)        { #name, type, offsetof(eha_rt_config_t, name), 1, 1 }
#define MF(name, type)        { "comedi." #name, type, offsetof(eha_comedi_config_t, name), 1, 2 }
#define TF(name, type)        { "twin." #name, type, offsetof(eha_twin_params_t, name), 1, 3 }

static const field_t FIELDS[] = {
    CF(kind, T_INT, 1),
    CF(n, T_INT, 1),
    CF(phi, T_DBL, EHA_MAX_ORDER *EHA_MAX_ORDER),
    CF(gamma, T_DBL, EHA_MAX_ORDER),
    CF(psi, T_DBL, EHA_MAX_ORDER),
    CF(obs_gain, T_DBL, EHA_MAX_ORDER),
    CF(x_eq, T_DBL, EHA_MAX_ORDER),
    CF(u_eq, T_DBL, 1),
    CF(k, T_DBL, EHA_MAX_ORDER),
    CF(c, T_DBL, EHA_MAX_ORDER),
    CF(phi_cl, T_DBL, EHA_MAX_ORDER *EHA_MAX_ORDER),
    CF(k_sw, T_DBL, 1),
    CF(switch_mode, T_INT, 1),
    CF(phi_bl, T_DBL, 1),
    CF(ff_nb, T_INT, 1),
    CF(ff_na, T_INT, 1),
    CF(ff_preview, T_INT, 1),
    CF(ff_b, T_DBL, EHA_MAX_FF_COEFS),
    CF(ff_a, T_DBL, EHA_MAX_FF_COEFS),
    CF(obs_dist, T_INT, 1),
    CF(comp_db, T_DBL, 1),
    CF(comp_db_width, T_DBL, 1),
    CF(comp_fc, T_DBL, 1),
    CF(comp_v_width, T_DBL, 1),
    CF(ilc_gain, T_DBL, 1),
    CF(ilc_q, T_DBL, 1),
    CF(kp, T_DBL, 1),
    CF(ki, T_DBL, 1),
    CF(kd, T_DBL, 1),
    CF(alpha, T_DBL, 1),
    CF(u_min, T_DBL, 1),
    CF(u_max, T_DBL, 1),
    CF(du_max, T_DBL, 1),
    CF(y_min, T_DBL, 1),
    CF(y_max, T_DBL, 1),
    CF(u_fault, T_DBL, 1),
    RF(ts, T_DBL),
    RF(read_timeout, T_DBL),
    RF(watchdog, T_INT),
    RF(y_lo, T_DBL),
    RF(y_hi, T_DBL),
    RF(rate_max, T_DBL),
    RF(u_safe, T_DBL),
    RF(safe_ramp, T_DBL),
    RF(priority, T_INT),
    RF(lock_memory, T_INT),
    RF(start_tolerance, T_DBL),
    RF(frozen_time, T_DBL),
    RF(frozen_tol, T_DBL),
    RF(frozen_u, T_DBL),
    { "comedi.device", T_STR, offsetof(eha_comedi_config_t, device), 64, 2 },
    MF(ai_subdevice, T_INT),
    MF(ai_channel, T_INT),
    MF(ai_range, T_INT),
    MF(ai_aref, T_INT),
    MF(ao_subdevice, T_INT),
    MF(ao_channel, T_INT),
    MF(ao_range, T_INT),
    MF(ao_aref, T_INT),
    MF(mm_per_volt, T_DBL),
    MF(mm_offset, T_DBL),
    MF(estop_subdevice, T_INT),
    MF(estop_channel, T_INT),
    MF(estop_active, T_INT),
    TF(ts, T_DBL),
    TF(tau_d, T_DBL),
    TF(n_sub, T_INT),
    TF(w_v, T_DBL),
    TF(zeta_v, T_DBL),
    TF(overlap, T_DBL),
    TF(q_n, T_DBL),
    TF(dp_n, T_DBL),
    TF(dp_tr, T_DBL),
    TF(g_v, T_DBL),
    TF(p_s, T_DBL),
    TF(p_t, T_DBL),
    TF(a_a, T_DBL),
    TF(a_b, T_DBL),
    TF(stroke, T_DBL),
    TF(v0_a, T_DBL),
    TF(v0_b, T_DBL),
    TF(beta, T_DBL),
    TF(c_in, T_DBL),
    TF(c_ex, T_DBL),
    TF(mass, T_DBL),
    TF(f_c, T_DBL),
    TF(f_s, T_DBL),
    TF(v_s, T_DBL),
    TF(v_eps, T_DBL),
    TF(b_v, T_DBL),
    TF(f_load, T_DBL),
    TF(k_es, T_DBL),
    TF(c_es, T_DBL),
    TF(noise_std, T_DBL),
    TF(quant, T_DBL),
    TF(seed, T_U64),
};

typedef struct {
    eha_controller_config_t ctl;
    eha_rt_config_t rt;
    eha_comedi_config_t comedi;
    eha_twin_params_t twin;
    char io[160];
    char ref[512];
    int have_ctl;
} app_config_t;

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

static int set_field(app_config_t *cfg, const field_t *f, char *val, const char *path, int line)
{
    char *base = f->where == 0   ? (char *)&cfg->ctl
                 : f->where == 1 ? (char *)&cfg->rt
                 : f->where == 2 ? (char *)&cfg->comedi
                                 : (char *)&cfg->twin;
    char *dst = base + f->offset;
    if (f->type == T_STR) {
        if (strlen(val) >= (size_t)f->count) {
            fprintf(stderr, "eharun: %s:%d: %s is too long\n", path, line, f->key);
            return -1;
        }
        strcpy(dst, val);
        return 0;
    }
    int got = 0;
    char *p = val;
    while (*p) {
        while (*p == ' ' || *p == ',' || *p == '\t') {
            ++p;
        }
        if (!*p) {
            break;
        }
        if (got >= f->count) {
            fprintf(stderr, "eharun: %s:%d: %s takes at most %d value(s)\n", path, line, f->key,
                    f->count);
            return -1;
        }
        char *end = NULL;
        errno = 0;
        if (f->type == T_DBL) {
            const double v = strtod(p, &end);
            memcpy(dst + sizeof(double) * (size_t)got, &v, sizeof(v));
        } else if (f->type == T_U64) {
            const unsigned long long v = strtoull(p, &end, 10);
            const uint64_t u = (uint64_t)v;
            memcpy(dst, &u, sizeof(u));
        } else {
            const long v = strtol(p, &end, 10);
            const int iv = (int)v;
            memcpy(dst, &iv, sizeof(iv));
        }
        if (end == p || errno != 0 || (*end && *end != ' ' && *end != ',' && *end != '\t')) {
            fprintf(stderr, "eharun: %s:%d: %s: not a number: %s\n", path, line, f->key, p);
            return -1;
        }
        ++got;
        p = end;
    }
    if (got == 0) {
        fprintf(stderr, "eharun: %s:%d: %s has no value\n", path, line, f->key);
        return -1;
    }
    return 0;
}

static int read_config(const char *path, app_config_t *cfg)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "eharun: cannot read %s: %s\n", path, strerror(errno));
        return -1;
    }
    char buf[8192];
    int line = 0, rc = 0;
    while (rc == 0 && fgets(buf, sizeof(buf), f)) {
        ++line;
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
            char *dst = key[0] == 'i' ? cfg->io : cfg->ref;
            const size_t cap = key[0] == 'i' ? sizeof(cfg->io) : sizeof(cfg->ref);
            if (strlen(val) >= cap) {
                fprintf(stderr, "eharun: %s:%d: %s is too long\n", path, line, key);
                rc = -1;
            } else {
                strcpy(dst, val);
            }
            continue;
        }
        const field_t *fd = NULL;
        for (size_t i = 0; i < sizeof(FIELDS) / sizeof(FIELDS[0]); ++i) {
            if (strcmp(FIELDS[i].key, key) == 0) {
                fd = &FIELDS[i];
            }
        }
        if (!fd) {
            fprintf(stderr, "eharun: %s:%d: unknown key %s\n", path, line, key);
            rc = -1;
            break;
        }
#ifdef EHA_SPEC_HEADER
        if (fd->where == 0) {
            fprintf(stderr, "eharun: %s:%d: %s: this eharun has its controller compiled in\n", path,
                    line, key);
            rc = -1;
            break;
        }
#endif
        cfg->have_ctl |= fd->where == 0;
        rc = set_field(cfg, fd, val, path, line);
    }
    fclose(f);
    return rc;
}

static double *read_ref(const char *path, uint64_t *n)
{
    FILE *f = fopen(path, "r");
    if (!f) {
        fprintf(stderr, "eharun: cannot read the reference %s: %s\n", path, strerror(errno));
        return NULL;
    }
    size_t cap = 4096, len = 0;
    double *r = malloc(cap * sizeof(double));
    char buf[256];
    int line = 0;
    while (r && fgets(buf, sizeof(buf), f)) {
        ++line;
        char *s = trim(buf);
        if (!*s || *s == '#') {
            continue;
        }
        char *end = NULL;
        const double v = strtod(s, &end);
        if (end == s || *trim(end) || !isfinite(v)) {
            fprintf(stderr, "eharun: %s:%d: not a finite position: %s\n", path, line, s);
            free(r);
            r = NULL;
            break;
        }
        if (len == cap) {
            double *g = cap < MAX_REF ? realloc(r, 2 * cap * sizeof(double)) : NULL;
            if (!g) {
                fprintf(stderr, "eharun: %s: reference too long\n", path);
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

static int write_summary(const char *dir, const eha_rt_loop_t *loop, const char *log_path)
{
    char tmp[1100], path[1100];
    snprintf(path, sizeof(path), "%s/rt_summary.json", dir);
    snprintf(tmp, sizeof(tmp), "%s/.rt_summary.json.tmp", dir);
    FILE *f = fopen(tmp, "w");
    if (!f) {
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
        fprintf(f, "{\"cause\": \"%s\", \"sample\": %llu, \"time\": ",
                eha_rt_fault_name(s->fault.cause), (unsigned long long)s->fault.sample);
        json_double(f, s->fault.time);
        fprintf(f, "}");
    }
    fprintf(f, "],\n  \"stop\": \"%s\",\n  \"safe_command\": ", eha_rt_stop_name(s->stop));
    json_double(f, loop->cfg.u_safe);
    fprintf(f, ",\n  \"log\": \"%s\",\n  \"log_dropped\": %llu\n}\n", log_path,
            (unsigned long long)s->log_dropped);
    if (fclose(f) != 0) {
        return -1;
    }
    return rename(tmp, path);
}

static int usage(void)
{
    fprintf(stderr, "usage: eharun CONFIG [--out DIR]\n");
    return 2;
}

int main(int argc, char **argv)
{
    const char *conf = NULL, *out = ".";
    for (int i = 1; i < argc; ++i) {
        if (strcmp(argv[i], "--out") == 0 && i + 1 < argc) {
            out = argv[++i];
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
    eha_comedi_config_default(&cfg.comedi, NULL);
    cfg.rt.read_timeout = 0.002;
    cfg.rt.watchdog = 4;
    cfg.rt.y_lo = -1e9;
    cfg.rt.y_hi = 1e9;
    cfg.rt.rate_max = INFINITY;
    cfg.rt.start_tolerance = 5.0;
    cfg.rt.priority = 80;
    cfg.rt.lock_memory = 1;
    if (read_config(conf, &cfg) != 0) {
        return 2;
    }
#ifdef EHA_SPEC_HEADER
    cfg.ctl = EHA_SPEC_SYMBOL;
    cfg.have_ctl = 1;
#endif
    if (!cfg.have_ctl || !cfg.io[0] || !cfg.ref[0] || !(cfg.rt.ts > 0)) {
        fprintf(stderr, "eharun: %s needs io, ref, ts and the controller's fields\n", conf);
        return 2;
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
    double *ref = read_ref(ref_path, &n);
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
        const long port = colon ? strtol(colon + 1, &end, 10) : -1;
        const int hl = colon ? (int)(colon - (cfg.io + 4)) : 0;
        if (!colon || hl <= 0 || hl >= (int)sizeof(host) || !end || *end) {
            fprintf(stderr, "eharun: io = udp:HOST:PORT, got %s\n", cfg.io);
            return 2;
        }
        snprintf(host, sizeof(host), "%.*s", hl, cfg.io + 4);
        if (eha_io_udp_init(&udp, host, (int)port, 1.0) != EHA_OK) {
            fprintf(stderr, "eharun: %s\n", udp.err);
            return 2;
        }
        io = eha_io_udp_interface(&udp);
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
    char log_path[1100];
    snprintf(log_path, sizeof(log_path), "%s/rt_log.csv", out);
    static eha_rt_log_t log;
    if (eha_rt_log_open(&log, log_path, 1u << 15, 0.25) != EHA_OK) {
        fprintf(stderr, "eharun: cannot write %s\n", log_path);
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
    if (write_summary(out, &loop, log_path) != 0 || log_rc != 0) {
        fprintf(stderr, "eharun: warning: could not write every result into %s\n", out);
    }
    printf("%llu samples, lateness p50 %.0f us p99 %.0f us max %.0f us, compute max %.1f us, "
           "overruns %llu, lost %llu, stopped: %s",
           (unsigned long long)s->samples, eha_rt_lateness_percentile(&loop, 50),
           eha_rt_lateness_percentile(&loop, 99), s->lateness_max_us, s->compute_max_us,
           (unsigned long long)s->overruns, (unsigned long long)s->lost, eha_rt_stop_name(s->stop));
    if (s->fault.cause) {
        printf(" (fault %s at sample %llu, t = %.3f s)", eha_rt_fault_name(s->fault.cause),
               (unsigned long long)s->fault.sample, s->fault.time);
    }
    printf("\n");
    if (s->fault.cause) {
        return 3;
    }
    if (s->stop == EHA_STOP_REQUEST) {
        return 128 + (g_signal ? (int)g_signal : SIGINT);
    }
    return 0;
}
