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
 */
#include "fmi_host.h"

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

    Fmu f = load_fmu(dir, model);
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    Component c = instantiate_fmu(&f, "host", guid, dir, &cb);
    if (!c) {
        fprintf(stderr, "host: fmi2Instantiate failed\n");
        return 4;
    }
    CHECK(f.setup(c, 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
    CHECK(f.enter_init(c), "fmi2EnterInitializationMode");
    for (int i = 7; i < argc; i++) {
        ValueRef vr = (ValueRef)strtoul(argv[i], NULL, 10);
        const char *eq = strchr(argv[i], '=');
        double v = eq ? atof(eq + 1) : 0.0;
        CHECK(f.set_real(c, &vr, 1, &v), "fmi2SetReal");
    }
    CHECK(f.exit_init(c), "fmi2ExitInitializationMode");

    double values[256];
    long n = (long)(stop / h + 0.5);
    for (long k = 0; k <= n; k++) {
        /* communication points t_k = k h, steps t_k - t_(k-1): no drift */
        if (k > 0)
            CHECK(f.do_step(c, (k - 1) * h, k * h - (k - 1) * h, 1), "fmi2DoStep");
        CHECK(f.get_real(c, out, n_out, values), "fmi2GetReal");
        printf("%.17g", k * h);
        for (size_t j = 0; j < n_out; j++)
            printf(",%.17g", values[j]);
        putchar('\n');
    }
    CHECK(f.terminate(c), "fmi2Terminate");
    f.free_instance(c);
    close_library(f.lib);
    return 0;
}
