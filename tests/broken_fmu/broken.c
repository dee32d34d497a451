/* A deliberately non-compliant FMI 2.0 co-simulation binary for the tests of
 * `cosim check` (tests/test_check.py): it accepts every call in every state,
 * any GUID and NULL callbacks, holds 256 Reals that nothing computes, keeps
 * one global instance (two instances share it), exports no FMU-state or
 * status functions, and its step writes one element past its array (what
 * `cosim check --sanitize` must catch). Each defect is one probe that fails. */
#include <stddef.h>
#include <string.h>

#define EXPORT __attribute__((visibility("default")))
typedef void *fmi2Component;
typedef unsigned int fmi2ValueReference;
typedef int fmi2Status;

static double values[256];   /* shared by every instance: the defect two-instances finds */
static double now;

EXPORT const char *fmi2GetTypesPlatform(void) { return "default"; }
EXPORT const char *fmi2GetVersion(void) { return "2.0"; }
EXPORT fmi2Status fmi2SetDebugLogging(fmi2Component c, int on, size_t n, const char *cats[])
{ (void)c; (void)on; (void)n; (void)cats; return 0; }
EXPORT fmi2Component fmi2Instantiate(const char *name, int type, const char *guid,
                                     const char *resources, const void *functions, int visible,
                                     int logging)
{
    (void)name; (void)type; (void)guid; (void)resources; (void)functions; (void)visible;
    (void)logging;
    return (fmi2Component)values;
}
EXPORT void fmi2FreeInstance(fmi2Component c) { (void)c; }
EXPORT fmi2Status fmi2SetupExperiment(fmi2Component c, int tol_defined, double tol, double start,
                                      int stop_defined, double stop)
{ (void)c; (void)tol_defined; (void)tol; (void)stop_defined; (void)stop; now = start; return 0; }
EXPORT fmi2Status fmi2EnterInitializationMode(fmi2Component c) { (void)c; return 0; }
EXPORT fmi2Status fmi2ExitInitializationMode(fmi2Component c) { (void)c; return 0; }
EXPORT fmi2Status fmi2Terminate(fmi2Component c) { (void)c; return 0; }
EXPORT fmi2Status fmi2Reset(fmi2Component c) { (void)c; memset(values, 0, sizeof values); return 0; }
EXPORT fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n, double v[])
{
    (void)c;
    for (size_t i = 0; i < n; i++)
        v[i] = values[vr[i] & 255];
    return 0;
}
EXPORT fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t n,
                              const double v[])
{
    (void)c;
    for (size_t i = 0; i < n; i++)
        values[vr[i] & 255] = v[i];
    return 0;
}
EXPORT fmi2Status fmi2DoStep(fmi2Component c, double t, double h, int no_prior)
{
    (void)c; (void)no_prior;
    now = t + h;                 /* no check of t or h */
    for (int i = 0; i <= 256; i++)  /* a state every instance shares; one past the end */
        values[i] += h;
    return 0;
}
