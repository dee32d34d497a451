/* A closed loop of FMI 2.0 co-simulation FMUs in C, stepped Jacobi style (every
 * FMU steps from the values of the last communication point): the bench of a
 * third-party simulator, in a form that also builds for Windows.
 *
 *   loop STOP STEP DIR,MODEL_ID,GUID ... -- SPEC ...
 *
 * The FMUs are numbered 0, 1, ... in the order given. A SPEC is
 *   i.vr=value  a start value of FMU i, set in initialization mode
 *   i.vr>j.vr   a connection: output vr of FMU i feeds input vr of FMU j
 *   @i.vr       an output to print
 * Prints one CSV row per communication point t_k = k STEP: the time and the
 * printed outputs.
 */
#include "fmi_host.h"

#define MAX_FMUS 8
#define MAX_SPECS 64

typedef struct {
    int from, to;
    ValueRef from_vr, to_vr;
} Link;

int main(int argc, char **argv)
{
    Fmu fmu[MAX_FMUS];
    Component comp[MAX_FMUS];
    Link links[MAX_SPECS], shown[MAX_SPECS];
    int n_fmu = 0, n_links = 0, n_shown = 0, i, a;
    if (argc < 4) {
        fprintf(stderr, "usage: %s STOP STEP DIR,MODEL_ID,GUID ... -- SPEC ...\n", argv[0]);
        return 2;
    }
    double stop = atof(argv[1]), h = atof(argv[2]);
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    for (a = 3; a < argc && strcmp(argv[a], "--") != 0; a++) {
        char *dir = argv[a], *model = strchr(dir, ','), *guid;
        if (!model || !(guid = strchr(model + 1, ',')) || n_fmu == MAX_FMUS) {
            fprintf(stderr, "loop: bad FMU argument %s\n", argv[a]);
            return 2;
        }
        *model++ = '\0';
        *guid++ = '\0';
        fmu[n_fmu] = load_fmu(dir, model);
        comp[n_fmu] = instantiate_fmu(&fmu[n_fmu], model, guid, dir, &cb);
        if (!comp[n_fmu]) {
            fprintf(stderr, "loop: fmi2Instantiate of %s failed\n", model);
            return 4;
        }
        CHECK(fmu[n_fmu].setup(comp[n_fmu], 0, 0.0, 0.0, 1, stop), "fmi2SetupExperiment");
        CHECK(fmu[n_fmu].enter_init(comp[n_fmu]), "fmi2EnterInitializationMode");
        n_fmu++;
    }
    for (a++; a < argc; a++) {
        Link l;
        unsigned vr, vr2;
        double value;
        int used = 0;
        if (sscanf(argv[a], "@%d.%u%n", &l.from, &vr, &used) == 2 && !argv[a][used]) {
            l.from_vr = vr;
            shown[n_shown++] = l;
        } else if (sscanf(argv[a], "%d.%u>%d.%u%n", &l.from, &vr, &l.to, &vr2, &used) == 4 &&
                   !argv[a][used]) {
            l.from_vr = vr;
            l.to_vr = vr2;
            links[n_links++] = l;
        } else if (sscanf(argv[a], "%d.%u=%lf%n", &l.from, &vr, &value, &used) == 3 &&
                   !argv[a][used] && l.from >= 0 && l.from < n_fmu) {
            ValueRef r = vr;
            CHECK(fmu[l.from].set_real(comp[l.from], &r, 1, &value), "fmi2SetReal");
            continue;
        } else {
            fprintf(stderr, "loop: bad SPEC %s\n", argv[a]);
            return 2;
        }
        if (l.from < 0 || l.from >= n_fmu || n_shown == MAX_SPECS || n_links == MAX_SPECS ||
            (argv[a][0] != '@' && (l.to < 0 || l.to >= n_fmu))) {
            fprintf(stderr, "loop: SPEC %s names no FMU or there are too many\n", argv[a]);
            return 2;
        }
    }
    for (i = 0; i < n_fmu; i++)
        CHECK(fmu[i].exit_init(comp[i]), "fmi2ExitInitializationMode");

    double value[MAX_SPECS];
    long n = (long)(stop / h + 0.5);
    for (long k = 0; k <= n; k++) {
        if (k > 0) {
            /* Jacobi: read every connection at t_(k-1), then step every FMU */
            for (i = 0; i < n_links; i++)
                CHECK(fmu[links[i].from].get_real(comp[links[i].from], &links[i].from_vr, 1,
                                                  &value[i]), "fmi2GetReal");
            for (i = 0; i < n_links; i++)
                CHECK(fmu[links[i].to].set_real(comp[links[i].to], &links[i].to_vr, 1,
                                                &value[i]), "fmi2SetReal");
            for (i = 0; i < n_fmu; i++)
                CHECK(fmu[i].do_step(comp[i], (k - 1) * h, k * h - (k - 1) * h, 1),
                      "fmi2DoStep");
        }
        printf("%.17g", k * h);
        for (i = 0; i < n_shown; i++) {
            CHECK(fmu[shown[i].from].get_real(comp[shown[i].from], &shown[i].from_vr, 1,
                                              &value[0]), "fmi2GetReal");
            printf(",%.17g", value[0]);
        }
        putchar('\n');
    }
    for (i = 0; i < n_fmu; i++) {
        CHECK(fmu[i].terminate(comp[i]), "fmi2Terminate");
        fmu[i].free_instance(comp[i]);
        close_library(fmu[i].lib);
    }
    return 0;
}
