/**
 * @file fields.h
 * @brief Configuration structs declared once: every field's name, type,
 *        admissible range, default, unit and meaning, for the struct itself,
 *        its parsers, its checks and its bindings.
 *
 * A config struct is an X-macro list of entries
 *
 *   X(name, KIND, count, lo, hi, flags, def, unit, file_key, file_unit, file_scale, doc, why)
 *
 *   name        the member, and the key of eharun's configuration
 *   KIND        DOUBLE, INT, BOOL (an int 0/1), U64, STR (char[count])
 *   count       elements (1 for a scalar), or a string's capacity
 *   lo, hi      admissible range, inclusive (of the value in the unit)
 *   flags       EHA_FIELD_REQUIRED: eharun needs it given; 0 otherwise
 *   def         value when not given (NAN: derived by the caller, see doc)
 *   unit        "s", "mm", "V", ...; "" for none
 *   file_key    where the rig file sets it ("watchdog.samples"), "" if nowhere
 *   file_unit   the rig file's unit; file value * file_scale = C value
 *   doc, why    what it means; why the range is what it is
 *
 * from which the struct's members (EHA_FIELD_MEMBER) and a table of
 * eha_field_t descriptors (EHA_FIELD_DESC) are generated.  The library exports
 * the tables (eha_rt_config_fields(), ...): eharun parses and checks its
 * configuration with them, and the Python binding reads them to build its
 * ctypes mirrors and the rig file's schema, so a range is written once.
 * Rules between fields (a read timeout below the sample time, ...) are code
 * beside the list, in the struct's check function.
 */
#ifndef EHA_FIELDS_H
#define EHA_FIELDS_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

/** What a field holds. */
typedef enum {
    EHA_FIELD_DOUBLE = 0,
    EHA_FIELD_INT = 1,
    EHA_FIELD_BOOL = 2, /**< an int, 0 or 1 */
    EHA_FIELD_U64 = 3,
    EHA_FIELD_STR = 4 /**< char[count], NUL-terminated */
} eha_field_kind_t;

/** Flags of a field. */
#define EHA_FIELD_REQUIRED 1u /**< eharun's configuration must give it */

/** One field of a config struct (generated from its X-macro list). */
typedef struct {
    const char *name;
    int kind; /**< eha_field_kind_t */
    size_t offset;
    int count;
    double lo, hi;
    unsigned flags;
    double def;
    const char *unit;
    const char *file_key;
    const char *file_unit;
    double file_scale;
    const char *doc;
    const char *why;
} eha_field_t;

/* --- generating a struct and its table from an X-macro list --------------- */
#define EHA_FIELD_CTYPE_DOUBLE double
#define EHA_FIELD_CTYPE_INT    int
#define EHA_FIELD_CTYPE_BOOL   int
#define EHA_FIELD_CTYPE_U64    uint64_t
#define EHA_FIELD_CTYPE_STR    char
#define EHA_FIELD_DIM_DOUBLE(n)
#define EHA_FIELD_DIM_INT(n)
#define EHA_FIELD_DIM_BOOL(n)
#define EHA_FIELD_DIM_U64(n)
#define EHA_FIELD_DIM_STR(n) [n]
/** A struct member: X(...) of a list as `EHA_FIELD_MEMBER` inside `typedef struct { ... }`. */
#define EHA_FIELD_MEMBER(name, kind, count, lo, hi, flags, def, unit, fkey, funit, fscale, doc,    \
                         why)                                                                      \
    EHA_FIELD_CTYPE_##kind name EHA_FIELD_DIM_##kind(count);
/** A descriptor of a member of STRUCT (wrap it: `#define D(...) EHA_FIELD_DESC(my_t, __VA_ARGS__)`). */
#define EHA_FIELD_DESC(STRUCT, name, kind, count, lo, hi, flags, def, unit, fkey, funit, fscale,   \
                       doc, why)                                                                   \
    { #name,                                                                                       \
      EHA_FIELD_##kind,                                                                            \
      offsetof(STRUCT, name),                                                                      \
      count,                                                                                       \
      lo,                                                                                          \
      hi,                                                                                          \
      flags,                                                                                       \
      def,                                                                                         \
      unit,                                                                                        \
      fkey,                                                                                        \
      funit,                                                                                       \
      fscale,                                                                                      \
      doc,                                                                                         \
      why },

/** The field called name among n, or NULL. */
const eha_field_t *eha_field_find(const eha_field_t *fields, size_t n, const char *name);

/** Parse text (numbers separated by spaces or commas; a string as is) into
 *  the field of the struct at base.  Integers must fit their C type and every
 *  number its range [lo, hi] (NaN never); *given gets the number of values
 *  read.  Returns 0, or -1 with a one-line message in err ("watchdog =
 *  4294967296 samples is outside ..."). */
int eha_field_parse(const eha_field_t *f, void *base, const char *text, int *given, char *err,
                    size_t errn);

/** Check the value the struct at base holds against the field's range
 *  (0, or -1 with a message as eha_field_parse). */
int eha_field_check(const eha_field_t *f, const void *base, char *err, size_t errn);

/** Check every field of a struct (the first failure's message in err). */
int eha_fields_check(const eha_field_t *fields, size_t n, const void *base, char *err, size_t errn);

/** Set every field to its default (NAN defaults leave the field as it is). */
void eha_fields_default(const eha_field_t *fields, size_t n, void *base);

/** sizeof(eha_field_t), for bindings that check their mirror. */
size_t eha_sizeof_field(void);

#ifdef __cplusplus
}
#endif

#endif /* EHA_FIELDS_H */
