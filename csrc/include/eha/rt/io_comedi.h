/**
 * @file io_comedi.h
 * @brief I/O driver: a DAQ card through Comedi (comedilib, Linux).
 *
 * Position from one analog input (volts -> mm: y = mm_offset + mm_per_volt
 * V), command to one analog output (V, clamped to the output range), both
 * with comedi_data_read / comedi_data_write (synchronous single-sample
 * instructions, microseconds on a PCI card; Comedi gives them no timeout, so
 * the deadline is checked after the read).  An optional digital input line
 * is an emergency stop (estop_subdevice >= 0; active level estop_active).
 *
 * Built only when comedilib is present (EHA_HAVE_COMEDI); otherwise init
 * returns EHA_ERR_ARG with a message saying so.  Without a card the driver
 * is tested at the library boundary only: opening a device that is not
 * there fails with Comedi's message, and the scaling is checked.
 */
#ifndef EHA_RT_IO_COMEDI_H
#define EHA_RT_IO_COMEDI_H

#include <math.h>

#include "eha/common.h"
#include "eha/fields.h"
#include "eha/rt/io.h"

#ifdef __cplusplus
extern "C" {
#endif

/* The DAQ's channels and scaling, declared once (columns: eha/fields.h); a rig
 * file's [comedi] table and eharun's comedi.<field> keys are these fields. */
/* clang-format off */
#define EHA_COMEDI_CONFIG_FIELDS(X) \
    X(device, STR, 64, 0, 0, 0, NAN, "", "", "", 1.0, "the Comedi device, e.g. /dev/comedi0 (from --io comedi:DEVICE)", "") \
    X(ai_subdevice, INT, 1, 0, 255, 0, 0, "", "comedi.ai_subdevice", "", 1.0, "analog input subdevice (position)", "") \
    X(ai_channel, INT, 1, 0, 65535, 0, 0, "", "comedi.ai_channel", "", 1.0, "analog input channel", "") \
    X(ai_range, INT, 1, 0, 255, 0, 0, "", "comedi.ai_range", "", 1.0, "analog input range index", "") \
    X(ai_aref, INT, 1, 0, 3, 0, 0, "", "comedi.ai_aref", "", 1.0, \
      "analog input reference: 0 ground, 1 common, 2 differential, 3 other", "Comedi's AREF_* values") \
    X(ao_subdevice, INT, 1, 0, 255, 0, 1, "", "comedi.ao_subdevice", "", 1.0, "analog output subdevice (valve)", "") \
    X(ao_channel, INT, 1, 0, 65535, 0, 0, "", "comedi.ao_channel", "", 1.0, "analog output channel", "") \
    X(ao_range, INT, 1, 0, 255, 0, 0, "", "comedi.ao_range", "", 1.0, "analog output range index", "") \
    X(ao_aref, INT, 1, 0, 3, 0, 0, "", "comedi.ao_aref", "", 1.0, "analog output reference (as ai_aref)", \
      "Comedi's AREF_* values") \
    X(mm_per_volt, DOUBLE, 1, -1e6, 1e6, 0, 1.0, "mm/V", "comedi.mm_per_volt", "mm/V", 1.0, \
      "position = mm_offset + mm_per_volt * AI volts (not 0)", "") \
    X(mm_offset, DOUBLE, 1, -1e6, 1e6, 0, 0.0, "mm", "comedi.mm_offset", "mm", 1.0, "position at 0 V", "") \
    X(estop_subdevice, INT, 1, -1, 255, 0, -1, "", "comedi.estop_subdevice", "", 1.0, \
      "digital input subdevice of an e-stop line (-1: none)", "") \
    X(estop_channel, INT, 1, 0, 65535, 0, 0, "", "comedi.estop_channel", "", 1.0, "e-stop line's channel", "") \
    X(estop_active, INT, 1, 0, 1, 0, 1, "", "comedi.estop_active", "", 1.0, "level of the e-stop line when pressed", "")
/* clang-format on */

/** Channels and scaling of a Comedi DAQ (generated from EHA_COMEDI_CONFIG_FIELDS). */
typedef struct {
    EHA_COMEDI_CONFIG_FIELDS(EHA_FIELD_MEMBER)
} eha_comedi_config_t;

/** The descriptors of eha_comedi_config_t's fields (*n of them). */
const eha_field_t *eha_comedi_config_fields(size_t *n);

typedef struct {
    eha_comedi_config_t cfg;
    void *dev; /**< comedi_t * */
    void *ai_rng, *ao_rng;
    unsigned int ai_max, ao_max;
    char err[160];
} eha_io_comedi_t;

/** 1 when this library was built with comedilib. */
int eha_io_comedi_available(void);
eha_status_t eha_io_comedi_init(eha_io_comedi_t *d, const eha_comedi_config_t *cfg);
eha_io_t eha_io_comedi_interface(eha_io_comedi_t *d);
size_t eha_sizeof_io_comedi(void);
size_t eha_sizeof_comedi_config(void);
/** Defaults: subdevices 0 (AI) and 1 (AO), channel 0, range 0, ground reference,
 *  1 mm/V, no e-stop line. */
void eha_comedi_config_default(eha_comedi_config_t *cfg, const char *device);

#ifdef __cplusplus
}
#endif

#endif /* EHA_RT_IO_COMEDI_H */
