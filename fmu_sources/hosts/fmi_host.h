/* What the test hosts share: loading an FMI 2.0 co-simulation binary
 * (dlopen, or LoadLibrary when built for Windows), the few FMI 2.0 types and
 * function pointers (declared from the standard's signatures: no FMI headers,
 * no Python), a logger to stderr and a status check. */
#ifndef FMI_HOST_H
#define FMI_HOST_H

#ifdef _MSC_VER
#define _CRT_SECURE_NO_WARNINGS /* MSVC: fopen, sscanf and strtok are standard C99 */
#endif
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
#include <direct.h>
#define current_dir _getcwd
#define IS_ABSOLUTE(p) ((p)[0] == '/' || (p)[0] == '\\' || ((p)[0] && (p)[1] == ':'))
#else
#include <dlfcn.h>
#include <unistd.h>
#ifdef __APPLE__
#define BINARY_FORMAT "%s/binaries/darwin64/%s.dylib"
#else
#define BINARY_FORMAT "%s/binaries/linux64/%s.so"
#endif
#define current_dir getcwd
#define IS_ABSOLUTE(p) ((p)[0] == '/')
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
typedef Status (*IntsFn)(Component c, const ValueRef *vr, size_t n, const int *values);
typedef Status (*DoStepFn)(Component c, double t, double h, int no_prior_state);
typedef void (*FreeFn)(Component c);

/* One loaded binary and the functions a co-simulation host calls. */
typedef struct {
    void *lib;
    InstantiateFn instantiate;
    SetupFn setup;
    ComponentFn enter_init, exit_init, terminate;
    RealsFn set_real, get_real;
    IntsFn set_integer, set_boolean; /* NULL when not exported: only an input file needs them */
    DoStepFn do_step;
    FreeFn free_instance;
} Fmu;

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

/* Load DIR/binaries/<platform>/MODEL.<ext>; exits with status 3 on failure. */
static Fmu load_fmu(const char *dir, const char *model)
{
    char path[4096];
    Fmu f;
    snprintf(path, sizeof path, BINARY_FORMAT, dir, model);
    f.lib = open_library(path);
    if (!f.lib) {
        fprintf(stderr, "host: loading %s failed: %s\n", path, library_error());
        exit(3);
    }
    f.instantiate = (InstantiateFn)symbol(f.lib, "fmi2Instantiate");
    f.setup = (SetupFn)symbol(f.lib, "fmi2SetupExperiment");
    f.enter_init = (ComponentFn)symbol(f.lib, "fmi2EnterInitializationMode");
    f.exit_init = (ComponentFn)symbol(f.lib, "fmi2ExitInitializationMode");
    f.set_real = (RealsFn)symbol(f.lib, "fmi2SetReal");
    f.get_real = (RealsFn)symbol(f.lib, "fmi2GetReal");
    f.set_integer = (IntsFn)library_symbol(f.lib, "fmi2SetInteger");
    f.set_boolean = (IntsFn)library_symbol(f.lib, "fmi2SetBoolean");
    f.do_step = (DoStepFn)symbol(f.lib, "fmi2DoStep");
    f.terminate = (ComponentFn)symbol(f.lib, "fmi2Terminate");
    f.free_instance = (FreeFn)symbol(f.lib, "fmi2FreeInstance");
    return f;
}

/* fmi2Instantiate as co-simulation with DIR/resources as a file URI
 * (file:///C:/dir on Windows, file:///dir elsewhere); a relative DIR is taken
 * from the current folder, as a URI must be absolute. NULL on failure. */
static Component instantiate_fmu(const Fmu *f, const char *name, const char *guid,
                                 const char *dir, const Callbacks *cb)
{
    char path[4096], resources[4200];
    path[0] = '\0';
    if (!IS_ABSOLUTE(dir) && current_dir(path, (int)sizeof path - 1))
        strcat(path, "/");
    else
        path[0] = '\0';
    strncat(path, dir, sizeof path - strlen(path) - 1);
#ifdef _WIN32
    for (char *p = path; *p; p++)
        if (*p == '\\')
            *p = '/';
#endif
    snprintf(resources, sizeof resources, "file://%s%s/resources", path[0] == '/' ? "" : "/",
             path);
    return f->instantiate(name, 1 /* co-simulation */, guid, resources, cb, 0, 0);
}

/* fmi2OK or fmi2Warning: the call did what it was asked. Anything else, a
 * value outside the fmi2Status enumeration (0..5) too, did not. */
#define STATUS_OK(s) ((s) == 0 || (s) == 1)

static const char *status_note(Status s)
{
    return (s >= 0 && s <= 5) ? "" : " (not an fmi2Status)";
}

#define CHECK(call, what)                                                   \
    do {                                                                    \
        Status s_ = (call);                                                 \
        if (!STATUS_OK(s_)) {                                               \
            fprintf(stderr, "host: %s returned status %d%s\n", what, s_,    \
                    status_note(s_));                                       \
            return 4;                                                       \
        }                                                                   \
    } while (0)

#endif /* FMI_HOST_H */
