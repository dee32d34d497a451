/* A small FMI 2.0 co-simulation FMU that misbehaves on request, for the
 * reliability tests of every surface that meets FMUs this project did not
 * write (cosim check, cosim run FILE.fmu, --system, cross-check, dist).
 * Built by tests/_hostile.py, which writes its modelDescription and passes
 * one compile-time switch per defect. Without a switch it is a correct FMU:
 *
 *   vr 0  Real     output  x      x' = k * u  (explicit Euler over the step)
 *   vr 1  Real     input   u      start 1
 *   vr 2  Real     parameter k    start 1
 *   vr 3  Integer  output  count  steps taken
 *   vr 4  Boolean  input   enable start true (false freezes x)
 *   vr 5  Integer  input   gain   start 1 (x' is multiplied by it)
 *   vr 6 ... HOSTILE_NVARS-1: Real locals, x at every step (a large model)
 *
 * The switches (each -D on the compiler line):
 *   HOSTILE_STDOUT      a C string printed on stdout at instantiation and at
 *                       every step (forged verdict lines, stray printf)
 *   HOSTILE_EXIT_AFTER_PRINT  _exit(0) right after the instantiation print
 *   HOSTILE_HELPER      fork a helper at instantiation that keeps the
 *                       inherited stdout/stderr open and sleeps for an hour
 *   HOSTILE_HELPER_SETSID  the helper also leaves the process group
 *   HOSTILE_HANG_AT=n   fmi2DoStep of step n never returns
 *   HOSTILE_LEAK_AT=n   from step n, every step allocates and touches 64 MiB
 *   HOSTILE_CRASH_AT=n  step n raises SIGSEGV
 *   HOSTILE_EXIT_AT=n   step n calls exit(3)
 *   HOSTILE_STATUS_AT=n, HOSTILE_STATUS=s  step n returns status s (e.g. -1, 7)
 *   HOSTILE_DISCARD_AT=n  step n returns fmi2Discard and reports, through
 *                       fmi2GetBooleanStatus(fmi2Terminated), that the
 *                       simulation ended at the last successful time
 *   HOSTILE_LOG         fmi2Instantiate logs a message with printf arguments
 *   HOSTILE_NVARS=N     number of value references (default 6)
 * Step numbers count from 1. */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#ifdef _WIN32
#define EXPORT __declspec(dllexport)
#else
#define EXPORT __attribute__((visibility("default")))
#endif

#ifndef HOSTILE_NVARS
#define HOSTILE_NVARS 6
#endif

typedef void *fmi2Component;
typedef void *fmi2ComponentEnvironment;
typedef void *fmi2FMUstate;
typedef unsigned int fmi2ValueReference;
typedef double fmi2Real;
typedef int fmi2Integer;
typedef int fmi2Boolean;
typedef char fmi2Char;
typedef const fmi2Char *fmi2String;
typedef char fmi2Byte;
typedef int fmi2Status;
enum { fmi2OK, fmi2Warning, fmi2Discard, fmi2Error, fmi2Fatal, fmi2Pending };
typedef int fmi2StatusKind;
enum { fmi2DoStepStatus, fmi2PendingStatus, fmi2LastSuccessfulTime, fmi2Terminated };

typedef void (*fmi2Logger)(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String,
                           fmi2String, ...);
typedef struct {
    fmi2Logger logger;
    void *(*allocateMemory)(size_t, size_t);
    void (*freeMemory)(void *);
    void *stepFinished;
    fmi2ComponentEnvironment componentEnvironment;
} fmi2CallbackFunctions;

enum { ST_INSTANTIATED, ST_INIT, ST_STEP, ST_TERMINATED, ST_ERROR };

typedef struct {
    double t, last_ok;
    double real[HOSTILE_NVARS];
    int count, gain, enable, state, terminated;
    const fmi2CallbackFunctions *cb;
    char name[64];
} Instance;

typedef struct {
    unsigned long long magic;      /* SNAPSHOT_MAGIC: foreign bytes are refused */
    double t, last_ok;
    double real[HOSTILE_NVARS];
    int count, gain, enable, state, terminated;
} Snapshot;
#define SNAPSHOT_MAGIC 0x484f5354494c4531ULL

#define VR_X 0
#define VR_U 1
#define VR_K 2
#define VR_COUNT 3
#define VR_ENABLE 4
#define VR_GAIN 5

static void say(Instance *c, fmi2Status status, const char *msg)
{
    if (c->cb && c->cb->logger)
        c->cb->logger(c->cb->componentEnvironment, c->name, status, "logAll", "%s", msg);
}

#define COMPONENT(c, ok_states)                                                   \
    Instance *inst = (Instance *)(c);                                             \
    if (!inst) return fmi2Error;                                                  \
    if (!((1 << inst->state) & (ok_states))) {                                    \
        say(inst, fmi2Error, "call not allowed in this state");                   \
        return fmi2Error;                                                         \
    }
#define ANY ((1 << ST_INSTANTIATED) | (1 << ST_INIT) | (1 << ST_STEP) | (1 << ST_TERMINATED))
#define READABLE ((1 << ST_INIT) | (1 << ST_STEP) | (1 << ST_TERMINATED))
#define SETTABLE ((1 << ST_INSTANTIATED) | (1 << ST_INIT) | (1 << ST_STEP))

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }

EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                                      const fmi2String cats[])
{
    COMPONENT(c, ANY);
    (void)on; (void)n; (void)cats;
    return fmi2OK;
}

static void reset(Instance *c)
{
    memset(c->real, 0, sizeof c->real);
    c->real[VR_U] = 1.0;
    c->real[VR_K] = 1.0;
    c->t = c->last_ok = 0.0;
    c->count = 0;
    c->gain = 1;
    c->enable = 1;
    c->terminated = 0;
    c->state = ST_INSTANTIATED;
}

EXPORT fmi2Component fmi2Instantiate(fmi2String name, int type, fmi2String guid,
                                     fmi2String resources, const fmi2CallbackFunctions *cb,
                                     fmi2Boolean visible, fmi2Boolean logging)
{
    (void)resources; (void)visible; (void)logging;
    if (!name || !guid || !cb || type != 1 || strcmp(guid, HOSTILE_GUID) != 0)
        return NULL;
#ifdef HOSTILE_STDOUT
    fputs(HOSTILE_STDOUT, stdout);
    fflush(stdout);
#ifdef HOSTILE_EXIT_AFTER_PRINT
    _exit(0);
#endif
#endif
#if defined(HOSTILE_HELPER) || defined(HOSTILE_HELPER_SETSID)
    if (fork() == 0) {
#ifdef HOSTILE_HELPER_SETSID
        setsid();
#endif
        sleep(3600);
        _exit(0);
    }
#endif
    Instance *c = calloc(1, sizeof *c);
    if (!c)
        return NULL;
    c->cb = cb;
    strncpy(c->name, name, sizeof c->name - 1);
    reset(c);
#ifdef HOSTILE_LOG
    if (cb->logger)
        cb->logger(cb->componentEnvironment, c->name, fmi2OK, "logAll",
                   "instantiated %s with %d values", name, HOSTILE_NVARS);
#endif
    return c;
}

EXPORT void fmi2FreeInstance(fmi2Component c) { free(c); }

EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean tol_defined, fmi2Real tol,
                                      fmi2Real start, fmi2Boolean stop_defined, fmi2Real stop)
{
    COMPONENT(c, 1 << ST_INSTANTIATED);
    (void)tol_defined; (void)tol; (void)stop_defined; (void)stop;
    inst->t = inst->last_ok = start;
    return fmi2OK;
}

EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    COMPONENT(c, 1 << ST_INSTANTIATED);
    inst->state = ST_INIT;
    return fmi2OK;
}

EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    COMPONENT(c, 1 << ST_INIT);
    inst->state = ST_STEP;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Terminate(fmi2Component c)
{
    COMPONENT(c, 1 << ST_STEP);
    inst->state = ST_TERMINATED;
    return fmi2OK;
}

EXPORT fmi2Status fmi2Reset(fmi2Component c)
{
    COMPONENT(c, ANY);
    reset(inst);
    return fmi2OK;
}

static int bad_vr(const fmi2ValueReference vr[], size_t n, fmi2ValueReference lo,
                  fmi2ValueReference hi)
{
    if (n && !vr)
        return 1;
    for (size_t i = 0; i < n; i++)
        if (vr[i] < lo || vr[i] > hi || (lo == 0 && vr[i] >= VR_COUNT && vr[i] <= VR_GAIN))
            return 1;
    return 0;
}

EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              fmi2Real v[])
{
    COMPONENT(c, READABLE);
    if (bad_vr(vr, n, 0, HOSTILE_NVARS - 1) || (n && !v))
        return fmi2Error;
    for (size_t i = 0; i < n; i++)
        v[i] = inst->real[vr[i]];
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const fmi2Real v[])
{
    COMPONENT(c, SETTABLE);
    if (bad_vr(vr, n, 0, HOSTILE_NVARS - 1) || (n && !v))
        return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_U && vr[i] != VR_K)
            return fmi2Error;
        if (vr[i] == VR_K && inst->state == ST_STEP)
            return fmi2Error;
        if (v[i] != v[i] || v[i] - v[i] != 0.0) {
            say(inst, fmi2Error, "non-finite value");
            return fmi2Error;
        }
    }
    for (size_t i = 0; i < n; i++)
        inst->real[vr[i]] = v[i];
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Integer v[])
{
    COMPONENT(c, READABLE);
    if ((n && (!vr || !v)))
        return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] == VR_COUNT) v[i] = inst->count;
        else if (vr[i] == VR_GAIN) v[i] = inst->gain;
        else return fmi2Error;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Integer v[])
{
    COMPONENT(c, ANY);
    if ((n && (!vr || !v)))
        return fmi2Error;
    for (size_t i = 0; i < n; i++)
        if (vr[i] != VR_GAIN)
            return fmi2Error;
    for (size_t i = 0; i < n; i++)
        inst->gain = v[i];
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 fmi2Boolean v[])
{
    COMPONENT(c, READABLE);
    if ((n && (!vr || !v)))
        return fmi2Error;
    for (size_t i = 0; i < n; i++) {
        if (vr[i] != VR_ENABLE)
            return fmi2Error;
        v[i] = inst->enable;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                 const fmi2Boolean v[])
{
    COMPONENT(c, ANY);
    if ((n && (!vr || !v)))
        return fmi2Error;
    for (size_t i = 0; i < n; i++)
        if (vr[i] != VR_ENABLE)
            return fmi2Error;
    for (size_t i = 0; i < n; i++)
        inst->enable = v[i] != 0;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                fmi2String v[])
{
    COMPONENT(c, READABLE);
    (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

EXPORT fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                                const fmi2String v[])
{
    COMPONENT(c, ANY);
    (void)vr; (void)v;
    return n ? fmi2Error : fmi2OK;
}

EXPORT fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h, fmi2Boolean no_prior)
{
    COMPONENT(c, 1 << ST_STEP);
    (void)no_prior;
    if (inst->terminated)
        return fmi2Error;
    if (!(h > 0.0) || h - h != 0.0 || t - t != 0.0 || t - inst->t > 1e-9 * (1.0 + h)
        || inst->t - t > 1e-9 * (1.0 + h)) {
        say(inst, fmi2Error, "bad step");
        return fmi2Error;
    }
    int step = inst->count + 1;
    (void)step;
#ifdef HOSTILE_STDOUT
    fputs(HOSTILE_STDOUT, stdout);
    fflush(stdout);
#endif
#ifdef HOSTILE_HANG_AT
    if (step >= HOSTILE_HANG_AT)
        for (;;)
            pause();
#endif
#ifdef HOSTILE_LEAK_AT
    if (step >= HOSTILE_LEAK_AT) {
        /* kept in a volatile global: else the compiler drops the unused block */
        static char *volatile leaked;
        size_t size = (size_t)64 << 20;
        char *p = malloc(size);
        if (p) {
            memset(p, 1, size);
            leaked = p;
        }
    }
#endif
#ifdef HOSTILE_CRASH_AT
    if (step == HOSTILE_CRASH_AT)
        raise(SIGSEGV);
#endif
#ifdef HOSTILE_EXIT_AT
    if (step == HOSTILE_EXIT_AT)
        exit(3);
#endif
#ifdef HOSTILE_DISCARD_AT
    if (step == HOSTILE_DISCARD_AT) {
        inst->terminated = 1;
        return fmi2Discard;
    }
#endif
    if (inst->enable)
        inst->real[VR_X] += h * inst->real[VR_K] * inst->real[VR_U] * inst->gain;
    for (int i = 6; i < HOSTILE_NVARS; i++)
        inst->real[i] = inst->real[VR_X];
    inst->t = t + h;
    inst->last_ok = inst->t;
    inst->count = step;
#ifdef HOSTILE_STATUS_AT
    if (step == HOSTILE_STATUS_AT)
        return HOSTILE_STATUS;
#endif
    return fmi2OK;
}

EXPORT fmi2Status fmi2CancelStep(fmi2Component c)
{
    COMPONENT(c, 1 << ST_STEP);
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *v)
{
    COMPONENT(c, ANY);
    (void)s; (void)v;
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *v)
{
    COMPONENT(c, ANY);
    if (s != fmi2LastSuccessfulTime || !v)
        return fmi2Discard;
    *v = inst->last_ok;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *v)
{
    COMPONENT(c, ANY);
    (void)s; (void)v;
    return fmi2Discard;
}

EXPORT fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *v)
{
    COMPONENT(c, ANY);
    if (s != fmi2Terminated || !v)
        return fmi2Discard;
    *v = inst->terminated;
    return fmi2OK;
}

EXPORT fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *v)
{
    COMPONENT(c, ANY);
    (void)s; (void)v;
    return fmi2Discard;
}

EXPORT fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                              size_t n, const fmi2Integer o[],
                                              const fmi2Real v[])
{
    COMPONENT(c, ANY);
    (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                               size_t n, const fmi2Integer o[], fmi2Real v[])
{
    COMPONENT(c, ANY);
    (void)vr; (void)n; (void)o; (void)v;
    return fmi2Error;
}

EXPORT fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                               size_t nu, const fmi2ValueReference z[],
                                               size_t nz, const fmi2Real du[], fmi2Real dz[])
{
    COMPONENT(c, ANY);
    (void)u; (void)nu; (void)z; (void)nz; (void)du; (void)dz;
    return fmi2Error;
}

/* FMU state: a heap copy of the instance's values */
EXPORT fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    COMPONENT(c, ANY);
    if (!s)
        return fmi2Error;
    Snapshot *snap = *s ? (Snapshot *)*s : malloc(sizeof *snap);
    if (!snap)
        return fmi2Error;
    snap->magic = SNAPSHOT_MAGIC;
    snap->t = inst->t; snap->last_ok = inst->last_ok;
    memcpy(snap->real, inst->real, sizeof snap->real);
    snap->count = inst->count; snap->gain = inst->gain; snap->enable = inst->enable;
    snap->state = inst->state; snap->terminated = inst->terminated;
    *s = snap;
    return fmi2OK;
}

EXPORT fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate s)
{
    COMPONENT(c, ANY);
    Snapshot *snap = (Snapshot *)s;
    if (!snap)
        return fmi2Error;
    inst->t = snap->t; inst->last_ok = snap->last_ok;
    memcpy(inst->real, snap->real, sizeof inst->real);
    inst->count = snap->count; inst->gain = snap->gain; inst->enable = snap->enable;
    inst->state = snap->state; inst->terminated = snap->terminated;
    return fmi2OK;
}

EXPORT fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *s)
{
    COMPONENT(c, ANY);
    if (s) {
        free(*s);
        *s = NULL;
    }
    return fmi2OK;
}

EXPORT fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate s, size_t *size)
{
    COMPONENT(c, ANY);
    if (!s || !size)
        return fmi2Error;
    *size = sizeof(Snapshot);
    return fmi2OK;
}

EXPORT fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate s, fmi2Byte *out,
                                        size_t size)
{
    COMPONENT(c, ANY);
    if (!s || !out || size < sizeof(Snapshot))
        return fmi2Error;
    memcpy(out, s, sizeof(Snapshot));
    return fmi2OK;
}

EXPORT fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte *in, size_t size,
                                          fmi2FMUstate *s)
{
    COMPONENT(c, ANY);
    if (!in || !s || size != sizeof(Snapshot))
        return fmi2Error;
    Snapshot *snap = malloc(sizeof *snap);
    if (!snap)
        return fmi2Error;
    memcpy(snap, in, sizeof *snap);
    if (snap->magic != SNAPSHOT_MAGIC || snap->state < ST_INSTANTIATED
        || snap->state > ST_TERMINATED) {
        free(snap);
        return fmi2Error;
    }
    *s = snap;
    return fmi2OK;
}
