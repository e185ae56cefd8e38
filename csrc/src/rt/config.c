#include "eha/rt/config.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define EHA_RT_DESC(...) EHA_FIELD_DESC(eha_rt_config_t, __VA_ARGS__)
static const eha_field_t FIELDS[] = { EHA_RT_CONFIG_FIELDS(EHA_RT_DESC) };
#define N_FIELDS (sizeof(FIELDS) / sizeof(FIELDS[0]))

const eha_field_t *eha_rt_config_fields(size_t *n)
{
    if (n) {
        *n = N_FIELDS;
    }
    return FIELDS;
}

void eha_rt_config_default(eha_rt_config_t *cfg)
{
    memset(cfg, 0, sizeof(*cfg));
    for (size_t i = 0; i < N_FIELDS; ++i) {
        if (isnan(FIELDS[i].def) && FIELDS[i].kind == EHA_FIELD_DOUBLE) {
            const double nan = NAN;
            memcpy((char *)cfg + FIELDS[i].offset, &nan, sizeof(nan));
        }
    }
    eha_fields_default(FIELDS, N_FIELDS, cfg);
}

int eha_rt_config_check(const eha_rt_config_t *cfg, char *err, size_t errn)
{
    char tmp[8];
    if (!err || !errn) {
        err = tmp;
        errn = sizeof(tmp);
    }
    if (eha_fields_check(FIELDS, N_FIELDS, cfg, err, errn) != 0) {
        return -1;
    }
    if (!(cfg->read_timeout < cfg->ts)) {
        snprintf(err, errn, "{read_timeout} (%.9g s) must be below the sample time {ts} (%.9g s)",
                 cfg->read_timeout, cfg->ts);
        return -1;
    }
    if (!(cfg->y_lo < cfg->y_hi)) {
        snprintf(err, errn, "{y_lo} (%.9g mm) must be below {y_hi} (%.9g mm)", cfg->y_lo,
                 cfg->y_hi);
        return -1;
    }
    if (!(fabs(cfg->u_safe) <= cfg->null_band) && !cfg->safe_open) {
        snprintf(
            err, errn,
            "{u_safe} = %.9g V is outside the valve's null band +-%.9g V ({null_band}): it would "
            "leave the valve open on every way out; if that is this valve's safe state, set "
            "{safe_open}",
            cfg->u_safe, cfg->null_band);
        return -1;
    }
    return 0;
}

static double max2(double a, double b)
{
    return a > b ? a : b;
}

static double min2(double a, double b)
{
    return a < b ? a : b;
}

double eha_rt_stall_limit(const eha_rt_config_t *cfg)
{
    return cfg->stall_limit > 0.0 ? cfg->stall_limit
                                  : min2(EHA_RT_STALL_MAX, (double)(cfg->watchdog + 1) * cfg->ts);
}

void eha_rt_desktop_settings(double p99_us, double max_us, eha_rt_config_t *cfg)
{
    const double ts = cfg->ts;
    const double given_stall = eha_rt_stall_limit(cfg);
    const double stall =
        min2(EHA_RT_DESKTOP_STALL_MAX, max2(max2(EHA_RT_DESKTOP_STALL_MIN, given_stall),
                                            EHA_RT_DESKTOP_STALL_FACTOR * max_us * 1e-6));
    const double rt = min2(EHA_RT_DESKTOP_READ_CAP * ts,
                           max2(EHA_RT_DESKTOP_READ_FLOOR * ts, 3.0 * p99_us * 1e-6 + 5e-4));
    const eha_field_t *wd = eha_field_find(FIELDS, N_FIELDS, "watchdog");
    const double samples = min2(wd->hi, ceil(stall / ts - 1e-9));
    cfg->stall_limit = max2(cfg->stall_limit, stall);
    cfg->read_timeout = max2(cfg->read_timeout, rt);
    cfg->watchdog = cfg->watchdog > (int)samples ? cfg->watchdog : (int)samples;
}
