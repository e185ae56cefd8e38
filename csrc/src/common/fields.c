#include "eha/fields.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const eha_field_t *eha_field_find(const eha_field_t *fields, size_t n, const char *name)
{
    for (size_t i = 0; i < n; ++i) {
        if (strcmp(fields[i].name, name) == 0) {
            return &fields[i];
        }
    }
    return NULL;
}

size_t eha_sizeof_field(void)
{
    return sizeof(eha_field_t);
}

static int out_of_range(const eha_field_t *f, const char *shown, char *err, size_t errn)
{
    const char *sp = f->unit[0] ? " " : "";
    if (err && errn) {
        snprintf(err, errn,
                 "%s = %s%s%s is outside the admissible range %.9g <= x <= %.9g%s%s%s%s%s", f->name,
                 shown, sp, f->unit, f->lo, f->hi, sp, f->unit, f->why[0] ? " (" : "", f->why,
                 f->why[0] ? ")" : "");
    }
    return -1;
}

static int check_number(const eha_field_t *f, double x, const char *shown, char *err, size_t errn)
{
    if (isnan(x) || x < f->lo || x > f->hi) {
        return out_of_range(f, shown, err, errn);
    }
    return 0;
}

static int is_sep(char c)
{
    return c == ' ' || c == ',' || c == '\t';
}

int eha_field_parse(const eha_field_t *f, void *base, const char *text, int *given, char *err,
                    size_t errn)
{
    char *dst = (char *)base + f->offset;
    int got = 0;
    if (given) {
        *given = 0;
    }
    if (f->kind == EHA_FIELD_STR) {
        const size_t len = strlen(text);
        if (len >= (size_t)f->count) {
            snprintf(err, errn, "%s is longer than %d characters", f->name, f->count - 1);
            return -1;
        }
        for (size_t i = 0; i < len; ++i) {
            if ((unsigned char)text[i] < 0x20 || text[i] == 0x7f) {
                snprintf(err, errn, "%s holds a control character (0x%02x)", f->name,
                         (unsigned)text[i]);
                return -1;
            }
        }
        memcpy(dst, text, len + 1);
        if (given) {
            *given = 1;
        }
        return 0;
    }
    const char *p = text;
    while (*p) {
        while (is_sep(*p)) {
            ++p;
        }
        if (!*p) {
            break;
        }
        if (got >= f->count) {
            snprintf(err, errn, "%s takes at most %d value%s", f->name, f->count,
                     f->count == 1 ? "" : "s");
            return -1;
        }
        const char *q = p;
        while (*q && !is_sep(*q)) {
            ++q;
        }
        char shown[48];
        snprintf(shown, sizeof(shown), "%.*s%s", (int)(q - p > 40 ? 40 : q - p), p,
                 q - p > 40 ? "..." : "");
        char *end = NULL;
        errno = 0;
        if (f->kind == EHA_FIELD_DOUBLE) {
            const double v = strtod(p, &end);
            if (end != q) {
                snprintf(err, errn, "%s: not a number: %s", f->name, shown);
                return -1;
            }
            if (check_number(f, v, shown, err, errn) != 0) {
                return -1;
            }
            memcpy(dst + sizeof(double) * (size_t)got, &v, sizeof(v));
        } else if (f->kind == EHA_FIELD_U64) {
            const unsigned long long v = *p == '-' ? 0 : strtoull(p, &end, 10);
            if (*p == '-' || end != q) {
                snprintf(err, errn, "%s: not a non-negative integer: %s", f->name, shown);
                return -1;
            }
            if (errno == ERANGE || (double)v > f->hi || (double)v < f->lo) {
                return out_of_range(f, shown, err, errn);
            }
            const uint64_t u = (uint64_t)v;
            memcpy(dst, &u, sizeof(u));
        } else {
            const long long v = strtoll(p, &end, 10);
            if (end != q) {
                snprintf(err, errn, "%s: not an integer: %s", f->name, shown);
                return -1;
            }
            /* the range first (it says what is admissible); then the C type, which it lies within */
            if (errno == ERANGE || (double)v < f->lo || (double)v > f->hi) {
                return out_of_range(f, shown, err, errn);
            }
            if (v < INT_MIN || v > INT_MAX || (f->kind == EHA_FIELD_BOOL && v != 0 && v != 1)) {
                snprintf(err, errn, "%s = %s does not fit %s", f->name, shown,
                         f->kind == EHA_FIELD_BOOL ? "a flag (0 or 1)" : "a C int");
                return -1;
            }
            const int iv = (int)v;
            memcpy(dst, &iv, sizeof(iv));
        }
        ++got;
        p = q;
    }
    if (got == 0) {
        snprintf(err, errn, "%s has no value", f->name);
        return -1;
    }
    if (given) {
        *given = got;
    }
    return 0;
}

int eha_field_check(const eha_field_t *f, const void *base, char *err, size_t errn)
{
    const char *src = (const char *)base + f->offset;
    char shown[48];
    for (int i = 0; i < (f->kind == EHA_FIELD_STR ? 0 : f->count); ++i) {
        double x;
        if (f->kind == EHA_FIELD_DOUBLE) {
            memcpy(&x, src + sizeof(double) * (size_t)i, sizeof(x));
        } else if (f->kind == EHA_FIELD_U64) {
            uint64_t u;
            memcpy(&u, src, sizeof(u));
            x = (double)u;
        } else {
            int v;
            memcpy(&v, src, sizeof(v));
            x = (double)v;
            if (f->kind == EHA_FIELD_BOOL && v != 0 && v != 1) {
                x = NAN;
            }
        }
        snprintf(shown, sizeof(shown), "%.9g", x);
        if (check_number(f, x, shown, err, errn) != 0) {
            return -1;
        }
    }
    return 0;
}

int eha_fields_check(const eha_field_t *fields, size_t n, const void *base, char *err, size_t errn)
{
    for (size_t i = 0; i < n; ++i) {
        if (eha_field_check(&fields[i], base, err, errn) != 0) {
            return -1;
        }
    }
    return 0;
}

void eha_fields_default(const eha_field_t *fields, size_t n, void *base)
{
    for (size_t i = 0; i < n; ++i) {
        const eha_field_t *f = &fields[i];
        char *dst = (char *)base + f->offset;
        if (isnan(f->def) || f->kind == EHA_FIELD_STR) {
            continue;
        }
        for (int j = 0; j < f->count; ++j) {
            if (f->kind == EHA_FIELD_DOUBLE) {
                memcpy(dst + sizeof(double) * (size_t)j, &f->def, sizeof(double));
            } else if (f->kind == EHA_FIELD_U64) {
                const uint64_t u = (uint64_t)f->def;
                memcpy(dst, &u, sizeof(u));
            } else {
                const int v = (int)f->def;
                memcpy(dst, &v, sizeof(v));
            }
        }
    }
}
