/* The FMI 2.0 co-simulation API on a table of scalar variables (fmu_model.h).
 *
 * The model's variables live in one array of doubles, indexed by value reference (Integer
 * variables hold integral values).  Parameters are set between fmi2Instantiate and
 * fmi2ExitInitializationMode, inputs at any time, outputs and constants never; every value is
 * checked against the variable's type and range, and a refused one is logged with its name,
 * value, unit and range and answered with fmi2Error (the value is not taken).  The model is
 * built at fmi2ExitInitializationMode: a configuration its init refuses is logged and answered
 * with fmi2Error, and the instance stays in initialisation mode so that the importer can set
 * other values and try again.  Nothing here aborts the importer's process. */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2_abi.h"
#include "fmu_generated.h"
#include "fmu_model.h"

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED };

typedef struct {
    fmi2CallbackLogger logger;
    fmi2CallbackFreeMemory free_memory;
    fmi2ComponentEnvironment env;
    char name[64];
    int state;
    int logging_on;
    double time;
    double v[FMU_N_VARS];
    fmu_model_t *model;
} instance_t;

static const char *STATUS_CATEGORY[] = { "logStatusOK",    "logStatusWarning", "logStatusDiscard",
                                         "logStatusError", "logStatusFatal",   "logStatusPending" };

/* One message to the importer's logger.  Importers treat the text as printf-style or not at
 * all, so the formatted text carries no '%' or '#' (FMI's variable-name escape). */
static void logf_(const instance_t *in, fmi2Status st, const char *fmt, ...)
{
    if (!in || !in->logger || (st == fmi2OK && !in->logging_on)) {
        return;
    }
    char msg[512];
    va_list ap;
    va_start(ap, fmt);
    vsnprintf(msg, sizeof msg, fmt, ap);
    va_end(ap);
    for (char *c = msg; *c; ++c) {
        if (*c == '%' || *c == '#') {
            *c = '_';
        }
    }
    in->logger(in->env, in->name, st, STATUS_CATEGORY[st], msg);
}

static void reset_values(instance_t *in)
{
    for (int i = 0; i < FMU_N_VARS; ++i) {
        in->v[i] = FMU_VARS[i].start;
    }
    in->time = 0.0;
    in->state = ST_INSTANTIATED;
}

FMI2_EXPORT const char *fmi2GetTypesPlatform(void)
{
    return "default";
}

FMI2_EXPORT const char *fmi2GetVersion(void)
{
    return "2.0";
}

FMI2_EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                           const fmi2String categories[])
{
    instance_t *in = c;
    (void)n;
    (void)categories;
    if (!in) {
        return fmi2Error;
    }
    in->logging_on = on != fmi2False;
    return fmi2OK;
}

FMI2_EXPORT fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                                          fmi2String resources, const fmi2CallbackFunctions *cb,
                                          fmi2Boolean visible, fmi2Boolean logging_on)
{
    (void)resources;
    (void)visible;
    if (!cb || !cb->allocateMemory || !cb->freeMemory) {
        return NULL; /* FMI 2.0 requires both; without them there is nowhere to put an instance */
    }
    instance_t probe;
    memset(&probe, 0, sizeof probe);
    probe.logger = cb->logger;
    probe.env = cb->componentEnvironment;
    snprintf(probe.name, sizeof probe.name, "%s", name ? name : FMU_MODEL_IDENTIFIER);
    if (type != fmi2CoSimulation) {
        logf_(&probe, fmi2Error, "%s is a co-simulation FMU only (no model exchange)",
              FMU_MODEL_IDENTIFIER);
        return NULL;
    }
    if (!guid || strcmp(guid, FMU_GUID) != 0) {
        logf_(&probe, fmi2Error, "GUID mismatch: the binary is %s, the model description says %s",
              FMU_GUID, guid ? guid : "(none)");
        return NULL;
    }
    instance_t *in = cb->allocateMemory(1, sizeof(instance_t));
    fmu_model_t *model = cb->allocateMemory(1, fmu_model_size());
    if (!in || !model) {
        logf_(&probe, fmi2Error, "out of memory");
        if (in) {
            cb->freeMemory(in);
        }
        if (model) {
            cb->freeMemory(model);
        }
        return NULL;
    }
    *in = probe;
    in->free_memory = cb->freeMemory;
    in->logging_on = logging_on != fmi2False;
    in->model = model;
    reset_values(in);
    return in;
}

FMI2_EXPORT void fmi2FreeInstance(fmi2Component c)
{
    instance_t *in = c;
    if (in) {
        fmi2CallbackFreeMemory f = in->free_memory;
        f(in->model);
        f(in);
    }
}

FMI2_EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                           fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop)
{
    instance_t *in = c;
    (void)tol_defined;
    (void)tol;
    (void)stop_defined;
    (void)stop;
    if (!in || in->state != ST_INSTANTIATED) {
        logf_(in, fmi2Error, "fmi2SetupExperiment is allowed only after fmi2Instantiate");
        return fmi2Error;
    }
    if (!isfinite(start)) {
        logf_(in, fmi2Error, "start time must be finite");
        return fmi2Error;
    }
    in->time = start;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    instance_t *in = c;
    if (!in || in->state != ST_INSTANTIATED) {
        logf_(in, fmi2Error,
              "fmi2EnterInitializationMode is allowed only once, after instantiation");
        return fmi2Error;
    }
    in->state = ST_INIT;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    instance_t *in = c;
    if (!in || in->state != ST_INIT) {
        logf_(in, fmi2Error, "fmi2ExitInitializationMode outside initialization mode");
        return fmi2Error;
    }
    const char *why = fmu_model_init(in->model, in->v);
    if (why) {
        logf_(in, fmi2Error, "%s refused its parameters: %s", FMU_MODEL_IDENTIFIER, why);
        return fmi2Error;
    }
    in->state = ST_STEP;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    instance_t *in = c;
    if (!in) {
        return fmi2Error;
    }
    in->state = ST_TERMINATED;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    instance_t *in = c;
    if (!in) {
        return fmi2Error;
    }
    reset_values(in);
    return fmi2OK;
}

/* Check a value for variable vr (type `type`) against the state and its range; NULL if it may
 * be taken. */
static fmi2Status check_set(instance_t *in, fmi2ValueReference vr, int type, double x)
{
    if (vr >= FMU_N_VARS || FMU_VARS[vr].type != type) {
        logf_(in, fmi2Error, "value reference %u is not a %s variable of %s", vr,
              type == FMU_REAL ? "Real" : "Integer", FMU_MODEL_IDENTIFIER);
        return fmi2Error;
    }
    const fmu_var_t *var = &FMU_VARS[vr];
    const int before_step = in->state == ST_INSTANTIATED || in->state == ST_INIT;
    if (var->causality == FMU_OUTPUT || var->causality == FMU_CONSTANT) {
        logf_(in, fmi2Error, "%s is an %s: it cannot be set", var->name,
              var->causality == FMU_OUTPUT ? "output" : "constant");
        return fmi2Error;
    }
    if (var->causality == FMU_PARAMETER && !before_step) {
        logf_(in, fmi2Error, "%s is a fixed parameter: set it before fmi2ExitInitializationMode",
              var->name);
        return fmi2Error;
    }
    if (in->state == ST_TERMINATED) {
        logf_(in, fmi2Error, "the instance is terminated");
        return fmi2Error;
    }
    if (isnan(x) || !(x >= var->min && x <= var->max)) {
        logf_(in, fmi2Error, "%s = %.17g %s is outside its range [%.17g, %.17g]", var->name, x,
              var->unit, var->min, var->max);
        return fmi2Error;
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   const fmi2Real value[])
{
    instance_t *in = c;
    if (!in || (n > 0 && (!vr || !value))) {
        return fmi2Error;
    }
    for (size_t i = 0; i < n; ++i) {
        if (check_set(in, vr[i], FMU_REAL, value[i]) != fmi2OK) {
            return fmi2Error;
        }
        in->v[vr[i]] = value[i];
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Integer value[])
{
    instance_t *in = c;
    if (!in || (n > 0 && (!vr || !value))) {
        return fmi2Error;
    }
    for (size_t i = 0; i < n; ++i) {
        if (check_set(in, vr[i], FMU_INTEGER, (double)value[i]) != fmi2OK) {
            return fmi2Error;
        }
        in->v[vr[i]] = (double)value[i];
    }
    return fmi2OK;
}

static fmi2Status check_get(instance_t *in, fmi2ValueReference vr, int type)
{
    if (vr >= FMU_N_VARS || FMU_VARS[vr].type != type) {
        logf_(in, fmi2Error, "value reference %u is not a %s variable of %s", vr,
              type == FMU_REAL ? "Real" : "Integer", FMU_MODEL_IDENTIFIER);
        return fmi2Error;
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                   fmi2Real value[])
{
    instance_t *in = c;
    if (!in || (n > 0 && (!vr || !value))) {
        return fmi2Error;
    }
    for (size_t i = 0; i < n; ++i) {
        if (check_get(in, vr[i], FMU_REAL) != fmi2OK) {
            return fmi2Error;
        }
        value[i] = in->v[vr[i]];
    }
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Integer value[])
{
    instance_t *in = c;
    if (!in || (n > 0 && (!vr || !value))) {
        return fmi2Error;
    }
    for (size_t i = 0; i < n; ++i) {
        if (check_get(in, vr[i], FMU_INTEGER) != fmi2OK) {
            return fmi2Error;
        }
        value[i] = (fmi2Integer)in->v[vr[i]];
    }
    return fmi2OK;
}

/* No Boolean or String variables: any value reference is unknown. */
static fmi2Status no_such(instance_t *in, size_t n, const char *type)
{
    if (n == 0) {
        return fmi2OK;
    }
    logf_(in, fmi2Error, "%s has no %s variables", FMU_MODEL_IDENTIFIER, type);
    return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return no_such(c, n, "Boolean");
}

FMI2_EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     fmi2String value[])
{
    (void)vr;
    (void)value;
    return no_such(c, n, "String");
}

FMI2_EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                      const fmi2Boolean value[])
{
    (void)vr;
    (void)value;
    return no_such(c, n, "Boolean");
}

FMI2_EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                     const fmi2String value[])
{
    (void)vr;
    (void)value;
    return no_such(c, n, "String");
}

static fmi2Status unsupported(fmi2Component c, const char *what)
{
    logf_(c, fmi2Error, "%s is not supported by %s (see its model description)", what,
          FMU_MODEL_IDENTIFIER);
    return fmi2Error;
}

FMI2_EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void)s;
    return unsupported(c, "fmi2GetFMUstate");
}

FMI2_EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    (void)s;
    return unsupported(c, "fmi2SetFMUstate");
}

FMI2_EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    (void)s;
    return unsupported(c, "fmi2FreeFMUstate");
}

FMI2_EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *n)
{
    (void)s;
    (void)n;
    return unsupported(c, "fmi2SerializedFMUstateSize");
}

FMI2_EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte b[],
                                             size_t n)
{
    (void)s;
    (void)b;
    (void)n;
    return unsupported(c, "fmi2SerializeFMUstate");
}

FMI2_EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte b[], size_t n,
                                               fmi2FMUstate *s)
{
    (void)b;
    (void)n;
    (void)s;
    return unsupported(c, "fmi2DeSerializeFMUstate");
}

FMI2_EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c,
                                                    const fmi2ValueReference unknown[], size_t nu,
                                                    const fmi2ValueReference known[], size_t nk,
                                                    const fmi2Real dv_known[], fmi2Real dv[])
{
    (void)unknown;
    (void)nu;
    (void)known;
    (void)nk;
    (void)dv_known;
    (void)dv;
    return unsupported(c, "fmi2GetDirectionalDerivative");
}

FMI2_EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                   size_t n, const fmi2Integer order[],
                                                   const fmi2Real value[])
{
    (void)vr;
    (void)n;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2SetRealInputDerivatives");
}

FMI2_EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                                    size_t n, const fmi2Integer order[],
                                                    fmi2Real value[])
{
    (void)vr;
    (void)n;
    (void)order;
    (void)value;
    return unsupported(c, "fmi2GetRealOutputDerivatives");
}

FMI2_EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    instance_t *in = c;
    (void)no_prior;
    if (!in || in->state != ST_STEP) {
        logf_(in, fmi2Error, "fmi2DoStep before fmi2ExitInitializationMode or after fmi2Terminate");
        return fmi2Error;
    }
    if (!(h > 0.0) || !isfinite(h) || fabs(t - in->time) > 1e-9 * (1.0 + fabs(t))) {
        logf_(in, fmi2Error,
              "fmi2DoStep(t = %.17g, h = %.17g): the instance is at t = %.17g and h must be > 0", t,
              h, in->time);
        return fmi2Error;
    }
    const char *why = fmu_model_step(in->model, in->v, t, h);
    if (why) {
        logf_(in, fmi2Error, "fmi2DoStep(t = %.17g, h = %.17g): %s", t, h, why);
        return fmi2Error;
    }
    in->time = t + h;
    return fmi2OK;
}

FMI2_EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    return unsupported(c, "fmi2CancelStep (steps are synchronous)");
}

FMI2_EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStatus (steps are synchronous)");
}

FMI2_EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    instance_t *in = c;
    if (in && value && s == fmi2LastSuccessfulTime) {
        *value = in->time;
        return fmi2OK;
    }
    return unsupported(c, "fmi2GetRealStatus other than fmi2LastSuccessfulTime");
}

FMI2_EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Integer *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetIntegerStatus");
}

FMI2_EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s,
                                            fmi2Boolean *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetBooleanStatus");
}

FMI2_EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s,
                                           fmi2String *value)
{
    (void)s;
    (void)value;
    return unsupported(c, "fmi2GetStringStatus");
}
