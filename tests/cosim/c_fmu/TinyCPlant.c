/* A first-order plant as a plain C FMI 2.0 co-simulation FMU, no Python inside: what any
 * third-party FMU looks like to the master. y(t + h) = a y + (1 - a) K u, a = exp(-h / TAU),
 * u held over the step (value references: u 0, y 1, t_last 2, the last step's
 * currentCommunicationPoint). Every call checks its component and counts, so wrong argument
 * types from the host come back as fmi2Error. */
#include <math.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define K 5.0
#define TAU 0.05

typedef struct {
    unsigned magic;
    double u, y, t_last;
} Plant;

#define MAGIC 0x5eed1234u

static Plant *plant_of(fmi2Component c) {
    Plant *p = (Plant *)c;
    return p != NULL && p->magic == MAGIC ? p : NULL;
}

static double *slot(Plant *p, fmi2ValueReference vr) {
    return vr == 0 ? &p->u : vr == 1 ? &p->y : vr == 2 ? &p->t_last : NULL;
}

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String location, const fmi2CallbackFunctions *functions,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)name; (void)guid; (void)location; (void)functions; (void)visible; (void)loggingOn;
    if (type != fmi2CoSimulation) return NULL;
    Plant *p = calloc(1, sizeof(Plant));
    if (p != NULL) p->magic = MAGIC;
    return p;
}

void fmi2FreeInstance(fmi2Component c) {
    Plant *p = plant_of(c);
    if (p != NULL) { p->magic = 0; free(p); }
}

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n, const fmi2String cats[]) {
    (void)on; (void)n; (void)cats;
    return plant_of(c) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tolDefined, fmi2Real tol,
                               fmi2Real start, fmi2Boolean stopDefined, fmi2Real stop) {
    (void)tolDefined; (void)tol; (void)start; (void)stopDefined; (void)stop;
    return plant_of(c) ? fmi2OK : fmi2Error;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) { return plant_of(c) ? fmi2OK : fmi2Error; }
fmi2Status fmi2ExitInitializationMode(fmi2Component c) { return plant_of(c) ? fmi2OK : fmi2Error; }
fmi2Status fmi2Terminate(fmi2Component c) { return plant_of(c) ? fmi2OK : fmi2Error; }

fmi2Status fmi2Reset(fmi2Component c) {
    Plant *p = plant_of(c);
    if (p == NULL) return fmi2Error;
    p->u = p->y = p->t_last = 0.0;
    return fmi2OK;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Plant *p = plant_of(c);
    if (p == NULL || nvr > 3) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        double *s = slot(p, vr[i]);
        if (s == NULL) return fmi2Error;
        value[i] = *s;
    }
    return fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Plant *p = plant_of(c);
    if (p == NULL || nvr > 1) return fmi2Error;
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 0) return fmi2Error;  /* only the input u */
        p->u = value[i];
    }
    return fmi2OK;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean noSetPrior) {
    Plant *p = plant_of(c);
    if (p == NULL || !(h > 0.0) || (noSetPrior != fmi2True && noSetPrior != fmi2False))
        return fmi2Error;
    double a = exp(-h / TAU);
    p->y = a * p->y + (1.0 - a) * K * p->u;
    p->t_last = t;
    return fmi2OK;
}

#define UNSUPPORTED(call, ...) \
    fmi2Status call(__VA_ARGS__) { return fmi2Error; }

UNSUPPORTED(fmi2GetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Integer v[])
UNSUPPORTED(fmi2GetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2Boolean v[])
UNSUPPORTED(fmi2GetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, fmi2String v[])
UNSUPPORTED(fmi2SetInteger, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Integer v[])
UNSUPPORTED(fmi2SetBoolean, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2Boolean v[])
UNSUPPORTED(fmi2SetString, fmi2Component c, const fmi2ValueReference vr[], size_t n, const fmi2String v[])
UNSUPPORTED(fmi2GetFMUstate, fmi2Component c, fmi2FMUstate *s)
UNSUPPORTED(fmi2SetFMUstate, fmi2Component c, fmi2FMUstate s)
UNSUPPORTED(fmi2FreeFMUstate, fmi2Component c, fmi2FMUstate *s)
UNSUPPORTED(fmi2SerializedFMUstateSize, fmi2Component c, fmi2FMUstate s, size_t *n)
UNSUPPORTED(fmi2SerializeFMUstate, fmi2Component c, fmi2FMUstate s, fmi2Byte b[], size_t n)
UNSUPPORTED(fmi2DeSerializeFMUstate, fmi2Component c, const fmi2Byte b[], size_t n, fmi2FMUstate *s)
UNSUPPORTED(fmi2GetDirectionalDerivative, fmi2Component c, const fmi2ValueReference u[], size_t nu,
            const fmi2ValueReference z[], size_t nz, const fmi2Real dv[], fmi2Real dz[])
UNSUPPORTED(fmi2SetRealInputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
            const fmi2Integer o[], const fmi2Real v[])
UNSUPPORTED(fmi2GetRealOutputDerivatives, fmi2Component c, const fmi2ValueReference vr[], size_t n,
            const fmi2Integer o[], fmi2Real v[])
UNSUPPORTED(fmi2CancelStep, fmi2Component c)
UNSUPPORTED(fmi2GetStatus, fmi2Component c, const fmi2StatusKind k, fmi2Status *v)
UNSUPPORTED(fmi2GetRealStatus, fmi2Component c, const fmi2StatusKind k, fmi2Real *v)
UNSUPPORTED(fmi2GetIntegerStatus, fmi2Component c, const fmi2StatusKind k, fmi2Integer *v)
UNSUPPORTED(fmi2GetBooleanStatus, fmi2Component c, const fmi2StatusKind k, fmi2Boolean *v)
UNSUPPORTED(fmi2GetStringStatus, fmi2Component c, const fmi2StatusKind k, fmi2String *v)
