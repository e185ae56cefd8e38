/**
 * @file fmu_model.h
 * @brief What a model gives the generic FMI 2.0 glue (fmu_glue.c).
 *
 * The glue implements the whole co-simulation API on a table of scalar variables (the one
 * modelDescription.xml lists, in the same order: value reference = index) and three hooks.
 * The table, the model's defaults and the model's identity come from a generated header,
 * fmu_generated.h (ehatrack.deploy.fmu writes it beside the sources in the FMU).
 */
#ifndef EHA_FMU_MODEL_H
#define EHA_FMU_MODEL_H

#include <stddef.h>

/** Causality and type of a variable. */
enum {
    FMU_PARAMETER = 0, /**< settable before initialisation (variability fixed) */
    FMU_INPUT = 1,     /**< settable at any time (continuous, held over a step) */
    FMU_OUTPUT = 2,    /**< computed by the model */
    FMU_CONSTANT = 3   /**< fixed by the model, readable only */
};
enum { FMU_REAL = 0, FMU_INTEGER = 1 };

typedef struct {
    const char *name;
    const char *unit;
    int causality;   /**< FMU_PARAMETER ... */
    int type;        /**< FMU_REAL or FMU_INTEGER */
    double start;    /**< default value (parameters, inputs, constants) */
    double min, max; /**< admissible range (parameters and inputs; -inf/inf: none) */
} fmu_var_t;

/** Everything of one FMU instance the glue does not know: the model's state. */
typedef struct fmu_model fmu_model_t;

/** Size of fmu_model_t, so the glue can allocate it with the importer's allocator. */
size_t fmu_model_size(void);
/** Build the model from the variable values v (parameters and inputs set); NULL on success, or a
 *  message that says which value was refused and why (the glue logs it, returns fmi2Error). */
const char *fmu_model_init(fmu_model_t *m, double *v);
/** Advance from t by h (s), reading inputs from v and writing outputs into v; NULL, or a message. */
const char *fmu_model_step(fmu_model_t *m, double *v, double t, double h);

#endif
