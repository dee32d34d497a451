/* A minimal FMI 2.0 co-simulation host in C: what a third-party simulator does.
 *
 *   host UNZIPDIR MODEL_IDENTIFIER GUID STOP STEP OUT_VRS [VR=VALUE ...]
 *
 * dlopen()s UNZIPDIR/binaries/linux64/MODEL_IDENTIFIER.so (built for Windows:
 * LoadLibrary()s binaries/win64/MODEL_IDENTIFIER.dll), instantiates it,
 * sets the given start values (parameters and inputs) in initialization mode,
 * steps from 0 to STOP (communication points k*STEP) and prints one CSV row
 * per communication point: the time and the Reals of OUT_VRS (comma-separated
 * value references).
 * No Python headers or libraries are involved: a pythonfmu FMU needs the host
 * process to provide libpython (LD_PRELOAD), which is what this host tests.
 *
 * The few FMI 2.0 types and prototypes are declared here from the standard's
 * function signatures.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifdef _WIN32
#include <windows.h>
#define BINARY_FORMAT "%s/binaries/win64/%s.dll"
static void *open_library(const char *path) { return (void *)LoadLibraryA(path); }
static void *library_symbol(void *lib, const char *name)
{
    return (void *)GetProcAddress((HMODULE)lib, name);
}
static const char *library_error(void)
{
    static char text[64];
    snprintf(text, sizeof text, "Windows error %lu", (unsigned long)GetLastError());
    return text;
}
static void close_library(void *lib) { FreeLibrary((HMODULE)lib); }
#else
#include <dlfcn.h>
#define BINARY_FORMAT "%s/binaries/linux64/%s.so"
static void *open_library(const char *path) { return dlopen(path, RTLD_NOW | RTLD_LOCAL); }
static void *library_symbol(void *lib, const char *name) { return dlsym(lib, name); }
static const char *library_error(void) { return dlerror(); }
static void close_library(void *lib) { dlclose(lib); }
#endif

typedef void *Component;
typedef unsigned int ValueRef;
typedef int Status; /* 0 ok, 1 warning, 2 discard, 3 error, 4 fatal, 5 pending */

typedef struct {
    void (*logger)(void *env, const char *instance, Status status, const char *category,
                   const char *message, ...);
    void *(*allocate)(size_t n, size_t size);
    void (*release)(void *p);
    void (*step_finished)(void *env, Status status);
    void *env;
} Callbacks;

typedef Component (*InstantiateFn)(const char *name, int type, const char *guid,
                                   const char *resources, const Callbacks *cb, int visible,
                                   int logging);
typedef Status (*SetupFn)(Component c, int tol_defined, double tol, double start,
                          int stop_defined, double stop);
typedef Status (*ComponentFn)(Component c);
typedef Status (*RealsFn)(Component c, const ValueRef *vr, size_t n, double *values);
typedef Status (*DoStepFn)(Component c, double t, double h, int no_prior_state);
typedef void (*FreeFn)(Component c);

static void logger(void *env, const char *instance, Status status, const char *category,
                   const char *message, ...)
{
    va_list args;
    (void)env;
    va_start(args, message);
    fprintf(stderr, "[%s %d %s] ", instance, status, category);
    vfprintf(stderr, message, args);
    fputc('\n', stderr);
    va_end(args);
}

static void *symbol(void *lib, const char *name)
{
    void *f = library_symbol(lib, name);
    if (!f) {
        fprintf(stderr, "host: missing %s: %s\n", name, library_error());
        exit(3);
    }
    return f;
}

#define CHECK(call, what)                                                   \
    do {                                                                    \
        Status s_ = (call);                                                 \
        if (s_ > 1) {                                                       \
            fprintf(stderr, "host: %s returned status %d\n", what, s_);     \
            return 4;                                                       \
        }                                                                   \
    } while (0)

int main(int argc, char **argv)
{
    if (argc < 7) {
        fprintf(stderr, "usage: %s UNZIPDIR MODEL_ID GUID STOP STEP OUT_VRS [VR=VALUE ...]\n",
                argv[0]);
        return 2;
    }
    const char *dir = argv[1], *model = argv[2], *guid = argv[3];
    double stop = atof(argv[4]), h = atof(argv[5]);

    ValueRef out[256];
    size_t n_out = 0;
    for (char *tok = strtok(argv[6], ","); tok && n_out < 256; tok = strtok(NULL, ","))
        out[n_out++] = (ValueRef)strtoul(tok, NULL, 10);

    char path[4096], resources[4096];
    snprintf(path, sizeof path, BINARY_FORMAT, dir, model);
    /* file:///C:/dir on Windows, file:///dir elsewhere */
    snprintf(resources, sizeof resources, "file://%s%s/resources", dir[0] == '/' ? "" : "/", dir);
    void *lib = open_library(path);
    if (!lib) {
        fprintf(stderr, "host: loading %s failed: %s\n", path, library_error());
        return 3;
    }
    InstantiateFn instantiate = (InstantiateFn)symbol(lib, "fmi2Instantiate");
    SetupFn setup = (SetupFn)symbol(lib, "fmi2SetupExperiment");
    ComponentFn enter_init = (ComponentFn)symbol(lib, "fmi2EnterInitializationMode");
    ComponentFn exit_init = (ComponentFn)symbol(lib, "fmi2ExitInitializationMode");
    RealsFn set_real = (RealsFn)symbol(lib, "fmi2SetReal");
    RealsFn get_real = (RealsFn)symbol(lib, "fmi2GetReal");
    DoStepFn do_step = (DoStepFn)symbol(lib, "fmi2DoStep");
    ComponentFn terminate = (ComponentFn)symbol(lib, "fmi2Terminate");
    FreeFn free_instance = (FreeFn)symbol(lib, "fmi2FreeInstance");

    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Component c = instantiate("host", 1 /* co-simulation */, guid, resources, &cb, 0, 0);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        return 4;
    }
    CHECK(setup(c, 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
    CHECK(enter_init(c), "fmi2EnterInitializationMode");
    for (int i = 7; i < argc; i++) {
        ValueRef vr = (ValueRef)strtoul(argv[i], NULL, 10);
        const char *eq = strchr(argv[i], '=');
        double v = eq ? atof(eq + 1) : 0.0;
        CHECK(set_real(c, &vr, 1, &v), "fmi2SetReal");
    }
    CHECK(exit_init(c), "fmi2ExitInitializationMode");

    double values[256];
    long n = (long)(stop / h + 0.5);
    for (long k = 0; k <= n; k++) {
        /* communication points t_k = k h, steps t_k - t_(k-1): no drift */
        if (k > 0)
            CHECK(do_step(c, (k - 1) * h, k * h - (k - 1) * h, 1), "fmi2DoStep");
        CHECK(get_real(c, out, n_out, values), "fmi2GetReal");
        printf("%.17g", k * h);
        for (size_t j = 0; j < n_out; j++)
            printf(",%.17g", values[j]);
        putchar('\n');
    }
    CHECK(terminate(c), "fmi2Terminate");
    free_instance(c);
    close_library(lib);
    return 0;
}
