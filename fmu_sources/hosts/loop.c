/* A closed loop of FMI 2.0 co-simulation FMUs in C: the bench of a third-party
 * simulator, in a form that also builds for Windows, the floor of
 * `cosim bench` (a C master calling the native FMUs directly), and the
 * release bundle's check of a loop without Python (-c).
 *
 *   loop [-g] [-t] [-c REF.csv] [-r TOL] [-f FILE] STOP STEP DIR,MODEL_ID,GUID ... -- SPEC ...
 *
 * The FMUs are numbered 0, 1, ... in the order given; DIR is the folder an FMU
 * was unzipped into (relative to the current folder, or absolute). A SPEC is
 *   i.vr=value  a start value of FMU i, set in initialization mode
 *   i.ivr=value the same for an Integer variable (fmi2SetInteger)
 *   i.vr>j.vr   a connection: output vr of FMU i feeds input vr of FMU j
 *   @i.vr       an output to print; @i.vr=NAME names its column
 * -f FILE reads more arguments from FILE in its place: words separated by
 * blanks or line breaks, a # to the end of its line a comment (the bundle's
 * loops/LOOP.txt hold a whole loop so).
 * Every step k (from t_k = k STEP to t_(k+1), with doStep(t_k, STEP)) is Jacobi
 * style by default: every FMU steps from the values of t_k. With -g it is
 * Gauss-Seidel in the order given, as cosim's master: each FMU reads the
 * outputs its predecessors have just produced. The printed outputs are kept in
 * memory (one fmi2GetReal per run of consecutive @ specs of one FMU) and printed
 * after the loop: one CSV row per communication point, the time and the
 * outputs, after a header line when some output is named. With -c REF.csv the
 * trace is compared with REF.csv instead (compare.h: the named outputs by
 * column name, the largest |deviation| per signal against TOL times the
 * signal's range, default 1e-9 (-r); PASS or FAIL, exit status 1 on FAIL).
 * With -t the stepping loop's CPU and wall seconds go to stderr as
 * "stepping: CPU_S WALL_S".
 */
#define _POSIX_C_SOURCE 200809L /* clock_gettime */
#include "fmi_host.h"
#include "compare.h"

/* seconds of wall clock and of this process's CPU */
#ifdef _WIN32
static double wall_seconds(void)
{
    LARGE_INTEGER f, c;
    QueryPerformanceFrequency(&f);
    QueryPerformanceCounter(&c);
    return (double)c.QuadPart / (double)f.QuadPart;
}
static double filetime_seconds(FILETIME f)
{
    return (double)(((unsigned long long)f.dwHighDateTime << 32) | f.dwLowDateTime) * 1e-7;
}
static double cpu_seconds(void)
{
    FILETIME created, exited, kernel, user;
    GetProcessTimes(GetCurrentProcess(), &created, &exited, &kernel, &user);
    return filetime_seconds(user) + filetime_seconds(kernel);
}
#else
#include <time.h>
static double clock_seconds(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}
static double wall_seconds(void) { return clock_seconds(CLOCK_MONOTONIC); }
static double cpu_seconds(void) { return clock_seconds(CLOCK_PROCESS_CPUTIME_ID); }
#endif

#define MAX_FMUS 8
#define MAX_SPECS 64
#define MAX_WORDS 4096

typedef struct {
    int from, to;
    ValueRef from_vr, to_vr;
} Link;

/* consecutive printed outputs of one FMU: read with one fmi2GetReal */
typedef struct {
    int fmu;
    size_t n;
    ValueRef vr[MAX_SPECS];
} Group;

/* The arguments with each "-f FILE" replaced by FILE's words (# to the end of
 * a line is a comment). The words point into buffers kept to the end of the
 * run. Returns the number of words, -1 on an unreadable file. */
static int expand_arguments(int argc, char **argv, char **words)
{
    int n = 0;
    for (int a = 0; a < argc; a++) {
        if (strcmp(argv[a], "-f") != 0 || a + 1 == argc) {
            if (n == MAX_WORDS)
                return -1;
            words[n++] = argv[a];
            continue;
        }
        FILE *fh = fopen(argv[++a], "rb");
        long size = -1;
        char *text = NULL;
        if (fh && fseek(fh, 0, SEEK_END) == 0 && (size = ftell(fh)) >= 0 &&
            fseek(fh, 0, SEEK_SET) == 0 && (text = malloc((size_t)size + 1)) != NULL)
            size = (long)fread(text, 1, (size_t)size, fh);
        if (fh)
            fclose(fh);
        if (!text) {
            fprintf(stderr, "loop: cannot read the argument file %s\n", argv[a]);
            return -1;
        }
        text[size] = '\0';
        for (char *p = text; *p;) {
            if (*p == '#')
                while (*p && *p != '\n')
                    *p++ = '\0';
            else if (strchr(" \t\r\n", *p))
                *p++ = '\0';
            else {
                if (n == MAX_WORDS)
                    return -1;
                words[n++] = p;
                while (*p && !strchr(" \t\r\n#", *p))
                    p++;
            }
        }
    }
    return n;
}

/* ",NAME" of a header, quoted as RFC 4180 asks when it holds a comma or a quote */
static void print_name(const char *name)
{
    if (!strpbrk(name, ",\"\r\n")) {
        printf(",%s", name);
        return;
    }
    printf(",\"");
    for (; *name; name++) {
        if (*name == '"')
            putchar('"');
        putchar(*name);
    }
    putchar('"');
}

int main(int argc_given, char **argv_given)
{
    static char *argv[MAX_WORDS];
    int argc = expand_arguments(argc_given, argv_given, argv);
    Fmu fmu[MAX_FMUS];
    Component comp[MAX_FMUS];
    Link links[MAX_SPECS];
    Group groups[MAX_SPECS];
    char *names[MAX_SPECS], unnamed[MAX_SPECS][24];
    int n_fmu = 0, n_links = 0, n_groups = 0, n_shown = 0, n_named = 0, i, j, a = 1;
    int gauss_seidel = 0, timing = 0;
    const char *reference = NULL;
    double tol = 1e-9;
    if (argc < 0)
        return 2;
    for (; a < argc && argv[a][0] == '-' && argv[a][1] && !argv[a][2]; a++) {
        if (argv[a][1] == 'g')
            gauss_seidel = 1;
        else if (argv[a][1] == 't')
            timing = 1;
        else if (argv[a][1] == 'c' && a + 1 < argc)
            reference = argv[++a];
        else if (argv[a][1] == 'r' && a + 1 < argc && (tol = atof(argv[++a])) > 0)
            continue;
        else
            break;
    }
    if (argc - a < 3 || !(tol > 0)) {
        fprintf(stderr, "usage: %s [-g] [-t] [-c REF.csv] [-r TOL] [-f FILE] STOP STEP "
                "DIR,MODEL_ID,GUID ... -- SPEC ...\n", argv[0]);
        return 2;
    }
    double stop = atof(argv[a]), h = atof(argv[a + 1]);
    Callbacks cb = {logger, calloc, free, NULL, NULL};
    for (a += 2; a < argc && strcmp(argv[a], "--") != 0; a++) {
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
        if (sscanf(argv[a], "@%d.%u%n", &l.from, &vr, &used) == 2 &&
            (!argv[a][used] || (argv[a][used] == '=' && argv[a][used + 1]))) {
            if (l.from < 0 || l.from >= n_fmu || n_shown == MAX_SPECS) {
                fprintf(stderr, "loop: SPEC %s names no FMU or there are too many\n", argv[a]);
                return 2;
            }
            if (!n_groups || groups[n_groups - 1].fmu != l.from) {
                groups[n_groups].fmu = l.from;
                groups[n_groups++].n = 0;
            }
            groups[n_groups - 1].vr[groups[n_groups - 1].n++] = vr;
            names[n_shown] = argv[a][used] ? argv[a] + used + 1 : NULL;
            snprintf(unnamed[n_shown], sizeof unnamed[n_shown], "%d.%u", l.from, vr);
            n_named += names[n_shown++] != NULL;
        } else if (sscanf(argv[a], "%d.%u>%d.%u%n", &l.from, &vr, &l.to, &vr2, &used) == 4 &&
                   !argv[a][used]) {
            if (l.from < 0 || l.from >= n_fmu || l.to < 0 || l.to >= n_fmu ||
                n_links == MAX_SPECS) {
                fprintf(stderr, "loop: SPEC %s names no FMU or there are too many\n", argv[a]);
                return 2;
            }
            l.from_vr = vr;
            l.to_vr = vr2;
            links[n_links++] = l;
        } else if (sscanf(argv[a], "%d.%u=%lf%n", &l.from, &vr, &value, &used) == 3 &&
                   !argv[a][used] && l.from >= 0 && l.from < n_fmu) {
            ValueRef r = vr;
            CHECK(fmu[l.from].set_real(comp[l.from], &r, 1, &value), "fmi2SetReal");
        } else if (sscanf(argv[a], "%d.i%u=%lf%n", &l.from, &vr, &value, &used) == 3 &&
                   !argv[a][used] && l.from >= 0 && l.from < n_fmu &&
                   fmu[l.from].set_integer) {
            ValueRef r = vr;
            int whole = (int)value;
            CHECK(fmu[l.from].set_integer(comp[l.from], &r, 1, &whole), "fmi2SetInteger");
        } else {
            fprintf(stderr, "loop: bad SPEC %s\n", argv[a]);
            return 2;
        }
    }
    for (i = 0; i < n_fmu; i++)
        CHECK(fmu[i].exit_init(comp[i]), "fmi2ExitInitializationMode");

    long n = (long)(stop / h + 0.5);
    size_t width = (size_t)n_shown;
    double *trace = malloc(sizeof(double) * (size_t)(n + 1) * (width ? width : 1));
    double value[MAX_SPECS];
    if (!trace) {
        fprintf(stderr, "loop: out of memory for %ld rows\n", n + 1);
        return 4;
    }
    double wall0 = wall_seconds(), cpu0 = cpu_seconds();
    for (long k = 0; k <= n; k++) {
        if (k > 0) {
            double t = (double)(k - 1) * h;
            if (gauss_seidel) {
                for (j = 0; j < n_fmu; j++) {
                    for (i = 0; i < n_links; i++) {
                        if (links[i].to != j)
                            continue;
                        CHECK(fmu[links[i].from].get_real(comp[links[i].from],
                                                          &links[i].from_vr, 1, &value[i]),
                              "fmi2GetReal");
                        CHECK(fmu[j].set_real(comp[j], &links[i].to_vr, 1, &value[i]),
                              "fmi2SetReal");
                    }
                    CHECK(fmu[j].do_step(comp[j], t, h, 1), "fmi2DoStep");
                }
            } else {
                for (i = 0; i < n_links; i++)
                    CHECK(fmu[links[i].from].get_real(comp[links[i].from], &links[i].from_vr,
                                                      1, &value[i]), "fmi2GetReal");
                for (i = 0; i < n_links; i++)
                    CHECK(fmu[links[i].to].set_real(comp[links[i].to], &links[i].to_vr, 1,
                                                    &value[i]), "fmi2SetReal");
                for (i = 0; i < n_fmu; i++)
                    CHECK(fmu[i].do_step(comp[i], t, h, 1), "fmi2DoStep");
            }
        }
        double *row = trace + (size_t)k * width;
        for (i = 0; i < n_groups; i++) {
            CHECK(fmu[groups[i].fmu].get_real(comp[groups[i].fmu], groups[i].vr, groups[i].n,
                                              row), "fmi2GetReal");
            row += groups[i].n;
        }
    }
    double cpu = cpu_seconds() - cpu0, wall = wall_seconds() - wall0;
    if (timing)
        fprintf(stderr, "stepping: %.9g %.9g\n", cpu, wall);
    int verdict = 0;
    if (reference)
        verdict = compare_trace(reference, trace, n + 1, width, names, h, tol);
    else if (n_named) {
        printf("time");
        for (i = 0; i < n_shown; i++)
            print_name(names[i] ? names[i] : unnamed[i]);
        putchar('\n');
    }
    for (long k = 0; !reference && k <= n; k++) {
        printf("%.17g", (double)k * h);
        for (size_t c = 0; c < width; c++)
            printf(",%.17g", trace[(size_t)k * width + c]);
        putchar('\n');
    }
    free(trace);
    for (i = 0; i < n_fmu; i++) {
        CHECK(fmu[i].terminate(comp[i]), "fmi2Terminate");
        fmu[i].free_instance(comp[i]);
        close_library(fmu[i].lib);
    }
    return verdict;
}
