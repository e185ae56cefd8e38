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

#include "eha/common.h"
#include "eha/rt/io.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct {
    char device[64]; /**< e.g. /dev/comedi0 */
    int ai_subdevice, ai_channel, ai_range, ai_aref;
    int ao_subdevice, ao_channel, ao_range, ao_aref;
    double mm_per_volt, mm_offset;
    int estop_subdevice, estop_channel, estop_active;
} eha_comedi_config_t;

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
