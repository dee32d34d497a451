/* A minimal FMI 2.0 co-simulation host in C: what a third-party simulator does.
 *
 *   host UNZIPDIR MODEL_IDENTIFIER GUID STOP STEP OUT_VRS [VR=VALUE ...] [@INPUTS]
 *
 * dlopen()s UNZIPDIR/binaries/linux64/MODEL_IDENTIFIER.so (built for Windows:
 * LoadLibrary()s binaries/win64/MODEL_IDENTIFIER.dll), instantiates it,
 * sets the given start values (parameters and inputs) in initialization mode,
 * steps from 0 to STOP (communication points k*STEP) and prints one CSV row
 * per communication point: the time and the Reals of OUT_VRS (comma-separated
 * value references).
 * A start value VR=VALUE is a Real; iVR=VALUE an Integer, bVR=VALUE a Boolean.
 * @INPUTS names a text file of inputs that change every step: a first line of
 * comma-separated typed value references (rVR, iVR or bVR), then one line of
 * values per communication point t_k, k = 0, 1, ..., set in initialization
 * mode (k = 0) and before each fmi2DoStep from t_k; after its last line the
 * inputs hold. Interpolating a signal onto the grid is the caller's job.
 * A doStep that returns fmi2Discard ends the run there, as FMI 2.0 allows
 * (the FMU cannot or will not go on, §4.2.3): the rows so far stand, one line
 * on stderr says where it ended, the exit status is 0. Any other status but
 * fmi2OK and fmi2Warning, a value outside 0..5 too, is an error (exit 4).
 * The rows are the host's own: before the FMU is loaded, stdout is kept for
 * them and the process's stdout is pointed at stderr, so what the FMU prints
 * lands in its log, never among the rows (POSIX; on Windows both share it).
 * No Python headers or libraries are involved: a pythonfmu FMU needs the host
 * process to provide libpython (LD_PRELOAD), which is what this host tests.
 */
#define _POSIX_C_SOURCE 200809L /* dup, dup2, fdopen */
#include "fmi_host.h"
#ifndef _WIN32
#include <unistd.h>
#endif

#define MAX_INPUTS 256

/* The @INPUTS file: its columns and the values of the current line. */
typedef struct {
    FILE *fh;
    size_t n;
    char type[MAX_INPUTS];
    ValueRef vr[MAX_INPUTS];
    double real[MAX_INPUTS];
    int whole[MAX_INPUTS];
} Inputs;

static char line[1 << 16];

/* Read the header of PATH into IN; 0 on success. */
static int open_inputs(Inputs *in, const char *path)
{
    in->n = 0;
    in->fh = fopen(path, "r");
    if (!in->fh || !fgets(line, sizeof line, in->fh)) {
        fprintf(stderr, "host: cannot read the input file %s\n", path);
        return 1;
    }
    for (char *tok = strtok(line, ",\r\n"); tok; tok = strtok(NULL, ",\r\n")) {
        if (in->n == MAX_INPUTS || !strchr("rib", tok[0])) {
            fprintf(stderr, "host: %s: bad column %s (rVR, iVR or bVR, at most %d)\n", path,
                    tok, MAX_INPUTS);
            return 1;
        }
        in->type[in->n] = tok[0];
        in->vr[in->n++] = (ValueRef)strtoul(tok + 1, NULL, 10);
    }
    return 0;
}

/* Set the values of IN on C: those of its next line if NEXT (the last ones
 * again after the last line), else the current ones again. */
static int set_inputs(const Fmu *f, Component c, Inputs *in, int next)
{
    if (next && fgets(line, sizeof line, in->fh)) {
        char *p = line;
        for (size_t j = 0; j < in->n; j++) {
            in->real[j] = strtod(p, &p);
            in->whole[j] = (int)in->real[j];
            p += (*p == ',');
        }
    }
    for (size_t j = 0; j < in->n; j++) {
        Status s;
        if (in->type[j] == 'r')
            s = f->set_real(c, &in->vr[j], 1, &in->real[j]);
        else if (!(in->type[j] == 'i' ? f->set_integer : f->set_boolean)) {
            fprintf(stderr, "host: the FMU exports no fmi2Set%s\n",
                    in->type[j] == 'i' ? "Integer" : "Boolean");
            return 4;
        } else
            s = (in->type[j] == 'i' ? f->set_integer : f->set_boolean)(c, &in->vr[j], 1,
                                                                        &in->whole[j]);
        if (!STATUS_OK(s)) {
            fprintf(stderr, "host: setting input %c%u returned status %d%s\n", in->type[j],
                    in->vr[j], s, status_note(s));
            return 4;
        }
    }
    return 0;
}

/* Set one start value VR=VALUE (Real), iVR=VALUE (Integer) or bVR=VALUE (Boolean). */
static int set_start(const Fmu *f, Component c, const char *spec)
{
    char type = (spec[0] == 'i' || spec[0] == 'b') ? *spec++ : 'r';
    ValueRef vr = (ValueRef)strtoul(spec, NULL, 10);
    const char *eq = strchr(spec, '=');
    double v = eq ? atof(eq + 1) : 0.0;
    int w = (int)v;
    IntsFn set = type == 'i' ? f->set_integer : f->set_boolean;
    if (type != 'r' && !set) {
        fprintf(stderr, "host: the FMU exports no fmi2Set%s\n", type == 'i' ? "Integer" :
                "Boolean");
        return 4;
    }
    CHECK(type == 'r' ? f->set_real(c, &vr, 1, &v) : set(c, &vr, 1, &w),
          type == 'r' ? "fmi2SetReal" : type == 'i' ? "fmi2SetInteger" : "fmi2SetBoolean");
    return 0;
}

/* The stream of the rows: stdout itself, moved out of the FMU's reach. */
static FILE *claim_stdout(void)
{
#ifndef _WIN32
    int rows = dup(1);
    if (rows >= 0 && dup2(2, 1) >= 0) {
        FILE *fh = fdopen(rows, "w");
        if (fh)
            return fh;
    }
#endif
    return stdout;
}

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

    FILE *rows = claim_stdout();
    Fmu f = load_fmu(dir, model);
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Component c = instantiate_fmu(&f, "host", guid, dir, &cb);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        return 4;
    }
    CHECK(f.setup(c, 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
    CHECK(f.enter_init(c), "fmi2EnterInitializationMode");
    Inputs in = {NULL, 0, {0}, {0}, {0}, {0}};
    for (int i = 7; i < argc; i++) {
        int failed = argv[i][0] == '@' ? open_inputs(&in, argv[i] + 1)
                                       : set_start(&f, c, argv[i]);
        if (failed)
            return failed == 1 ? 2 : failed;
    }
    if (in.fh && set_inputs(&f, c, &in, 1))
        return 4;
    CHECK(f.exit_init(c), "fmi2ExitInitializationMode");

    double values[256];
    long n = (long)(stop / h + 0.5);
    for (long k = 0; k <= n; k++) {
        /* communication points t_k = k h, steps t_k - t_(k-1): no drift */
        if (k > 0) {
            Status s = f.do_step(c, (k - 1) * h, k * h - (k - 1) * h, 1);
            if (s == 2) {
                fprintf(stderr, "host: fmi2DoStep from t = %.9g returned fmi2Discard: "
                        "the FMU ended the run at t = %.9g\n", (k - 1) * h, (k - 1) * h);
                break;
            }
            CHECK(s, "fmi2DoStep");
        }
        CHECK(f.get_real(c, out, n_out, values), "fmi2GetReal");
        fprintf(rows, "%.17g", k * h);
        for (size_t j = 0; j < n_out; j++)
            fprintf(rows, ",%.17g", values[j]);
        fputc('\n', rows);
        /* the inputs at t_k, for the step from t_k (set again at t_0, as fmpy does) */
        if (k < n && in.fh && set_inputs(&f, c, &in, k > 0))
            return 4;
    }
    fflush(rows);
    CHECK(f.terminate(c), "fmi2Terminate");
    f.free_instance(c);
    close_library(f.lib);
    return fclose(rows) == 0 ? 0 : 4;
}
