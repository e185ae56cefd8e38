/**
 * @file config.h
 * @brief The real-time loop's settings (eha_rt_config_t), declared once.
 *
 * EHA_RT_CONFIG_FIELDS is the one declaration of every setting (see
 * eha/fields.h for the columns): the struct is generated from it, eharun
 * parses its configuration with the exported table, and the Python binding
 * builds its mirror and the rig file's schema (`ehatrack schema rig`) from
 * the same table.  Ranges are chosen so that no value can wrap an integer or
 * switch a check off without saying so (a margin of 1e308 is refused, a 0
 * that means "off" is documented as such).
 */
#ifndef EHA_RT_CONFIG_H
#define EHA_RT_CONFIG_H

#include <math.h>
#include <stddef.h>

#include "eha/fields.h"

#ifdef __cplusplus
extern "C" {
#endif

/** The longest stall of the loop that is not a fault, s (the stall_limit field's maximum). */
#define EHA_RT_STALL_MAX 1.0

/* clang-format off */
#define EHA_RT_CONFIG_FIELDS(X) \
    X(ts, DOUBLE, 1, 1e-4, 1.0, EHA_FIELD_REQUIRED, NAN, "s", "", "", 1.0, \
      "sample time: the controller's and the plant's (from the spec)", "") \
    X(read_timeout, DOUBLE, 1, 1e-5, 1.0, EHA_FIELD_REQUIRED, 0.002, "s", "watchdog.read_timeout_ms", "ms", 1e-3, \
      "a reading is due this long after its sample instant (below the sample time)", "") \
    X(watchdog, INT, 1, 0, 1000, EHA_FIELD_REQUIRED, 4, "samples", "watchdog.samples", "samples", 1.0, \
      "consecutive lost, late or stale readings ridden out on the observer's prediction", \
      "more would run the valve blind for seconds") \
    X(y_lo, DOUBLE, 1, -1e5, 1e5, EHA_FIELD_REQUIRED, NAN, "mm", "", "", 1.0, \
      "plausible sensor range, low end (a rig file sets -[plant] range_margin_mm)", \
      "a finite range: beyond 100 m the range check would be off") \
    X(y_hi, DOUBLE, 1, -1e5, 1e5, EHA_FIELD_REQUIRED, NAN, "mm", "", "", 1.0, \
      "plausible sensor range, high end (a rig file sets stroke + [plant] range_margin_mm)", \
      "a finite range: beyond 100 m the range check would be off") \
    X(rate_max, DOUBLE, 1, 1.0, 1e4, EHA_FIELD_REQUIRED, NAN, "mm/s", "plant.rate_max_mm_s", "mm/s", 1.0, \
      "plausible speed: a faster reading is a fault (a rig file's default: 1.5 x the valve's no-load reach)", \
      "10 m/s is beyond any hydraulic cylinder: a larger limit would switch the rate check off") \
    X(u_safe, DOUBLE, 1, -10.0, 10.0, EHA_FIELD_REQUIRED, NAN, "V", "safe.command_v", "V", 1.0, \
      "safe valve command written on every way out (a rig file's default: the spec's limits.u_fault); " \
      "within the null band unless allowed outside it", "the valve's command range") \
    X(safe_ramp, DOUBLE, 1, 0.0, 1e4, EHA_FIELD_REQUIRED, 0.0, "V/s", "safe.ramp_v_s", "V/s", 1.0, \
      "ramp rate towards the safe command; 0 steps to it", "") \
    X(safe_ramp_time, DOUBLE, 1, 1e-3, 2.0, 0, 2.0, "s", "safe.ramp_time_s", "s", 1.0, \
      "the safe ramp arrives within this: a slower rate is sped up (the loop also reads 0 as 2 s)", \
      "a valve left open longer than 2 s on the way out is not a safe state") \
    X(stall_limit, DOUBLE, 1, 0.0, EHA_RT_STALL_MAX, 0, 0.0, "s", "watchdog.stall_ms", "ms", 1e-3, \
      "a wake-up of the loop later than this is a stall fault (the loop's own, not the link's); " \
      "0: the watchdog's (watchdog + 1) samples, at most 1 s; none for a plant that waits for the loop (sim)", \
      "a loop asleep for longer than a second has left the valve on its last command: " \
      "a larger limit would switch the stall check off") \
    X(priority, INT, 1, 0, 99, 0, 80, "", "scheduling.priority", "", 1.0, \
      "SCHED_FIFO priority where permitted (0: normal scheduling)", "Linux's real-time priorities") \
    X(lock_memory, BOOL, 1, 0, 1, 0, 1, "", "scheduling.lock_memory", "", 1.0, \
      "lock the process's memory (mlockall) where permitted", "") \
    X(start_tolerance, DOUBLE, 1, 0.0, 1000.0, EHA_FIELD_REQUIRED, 5.0, "mm", "plant.start_tolerance_mm", "mm", 1.0, \
      "the plant must rest this close to the reference's start", "") \
    X(frozen_time, DOUBLE, 1, 0.0, 60.0, EHA_FIELD_REQUIRED, 0.5, "s", "frozen.time_s", "s", 1.0, \
      "frozen sensor: a reading that stays within the tolerance this long while the mean command is beyond " \
      "the open command is a fault (0: the check is off)", "") \
    X(frozen_tol, DOUBLE, 1, 0.0, 10.0, EHA_FIELD_REQUIRED, 0.01, "mm", "frozen.tol_mm", "mm", 1.0, \
      "movement within which a reading counts as frozen", \
      "a reading that moves 10 mm is not frozen: a wider tolerance would switch the check off") \
    X(frozen_u, DOUBLE, 1, 0.001, 10.0, EHA_FIELD_REQUIRED, 1.0, "V", "frozen.command_v", "V", 1.0, \
      "mean command beyond which the valve counts as open", \
      "beyond the 10 V command range the valve would never count as open: the check would be off") \
    X(null_band, DOUBLE, 1, 0.0, 10.0, EHA_FIELD_REQUIRED, 0.2, "V", "safe.null_band_v", "V", 1.0, \
      "the valve's null band: a command within +-null_band leaves it closed (spool overlap; default: the " \
      "shipped twin's 2 % overlap)", "") \
    X(safe_open, BOOL, 1, 0, 1, 0, 0, "", "safe.allow_outside_null_band", "", 1.0, \
      "accept a safe command outside the null band (a valve whose safe state is not closed, e.g. a " \
      "retract): every way out then leaves the valve open, and a warning says so", "")
/* clang-format on */

/** Settings of the real-time loop (generated from EHA_RT_CONFIG_FIELDS). */
typedef struct {
    EHA_RT_CONFIG_FIELDS(EHA_FIELD_MEMBER)
} eha_rt_config_t;

/** The descriptors of eha_rt_config_t's fields (*n of them). */
const eha_field_t *eha_rt_config_fields(size_t *n);

/** Every field within its range and the rules between them (read_timeout
 *  below ts, y_lo below y_hi, u_safe within the null band unless safe_open).
 *  Returns 0, or -1 with a one-line message in err that names fields as
 *  {name}, for the caller to put its own names there (eharun drops the
 *  braces; the rig file's loader writes its keys). */
int eha_rt_config_check(const eha_rt_config_t *cfg, char *err, size_t errn);

/** The stall limit cfg asks for, s: stall_limit, or when that is 0 the watchdog's
 *  (watchdog + 1) periods, at most EHA_RT_STALL_MAX. */
double eha_rt_stall_limit(const eha_rt_config_t *cfg);

/** Every setting at its declared default (ts, y_lo, y_hi, rate_max, u_safe
 *  have none: NAN, which the check refuses until they are set). */
void eha_rt_config_default(eha_rt_config_t *cfg);

/* The desktop profile (`--profile desktop` of ehatrack run and eharun): deadlines sized from
 * the machine's measured wake-up latency, for HIL simulation on an ordinary PC. */
#define EHA_RT_DESKTOP_STALL_FACTOR 10.0 /**< the stall limit: this many times the max latency */
#define EHA_RT_DESKTOP_STALL_MIN    0.1  /**< s */
#define EHA_RT_DESKTOP_STALL_MAX    EHA_RT_STALL_MAX /**< s */
#define EHA_RT_DESKTOP_READ_FLOOR   0.6 /**< the read deadline at least this many periods */
#define EHA_RT_DESKTOP_READ_CAP     0.8 /**< and at most this many */

/** Loosen cfg's read_timeout, stall_limit and watchdog for a machine whose timer wake-up
 *  latency is p99_us / max_us (eha_rt_probe_latency()), never tightening what cfg has:
 *  the stall limit is EHA_RT_DESKTOP_STALL_FACTOR x max, within [EHA_RT_DESKTOP_STALL_MIN,
 *  EHA_RT_DESKTOP_STALL_MAX] s; the watchdog rides out as many samples of silence (the HIL
 *  server runs on the same PC and stalls alike; at most the field's maximum); the read is due
 *  3 x p99 + 0.5 ms after its instant, within [EHA_RT_DESKTOP_READ_FLOOR,
 *  EHA_RT_DESKTOP_READ_CAP] periods (the server, on the normal scheduler of a busy PC,
 *  answers late more often than the probe's thread wakes late). */
void eha_rt_desktop_settings(double p99_us, double max_us, eha_rt_config_t *cfg);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_CONFIG_H */
