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
