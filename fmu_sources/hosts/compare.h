/* loop.c's check of its own trace against a reference CSV (the bundle's
 * reference CSV files, written by `cosim dist` from the project's master), so that
 * a loop built from the FMUs can be judged without Python.
 *
 * The reference is RFC 4180 CSV: a header of column names (a name holding a
 * comma or a quote is quoted, its quotes doubled), then rows of numbers. Its
 * "time" column picks the loop's row (t = k STEP: the reference may keep every
 * Nth row only); the loop's named outputs (@i.vr=NAME) are matched to columns
 * by name. A signal passes if its largest |deviation| is at most TOL times the
 * reference column's range (max - min; its largest |value| if constant, 1 if
 * that is 0 too). Standard C only, no libm. */
#ifndef COMPARE_H
#define COMPARE_H

#include <math.h> /* HUGE_VAL only: nothing to link */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_COLUMNS 256
#define MAX_NAME 256

typedef struct {
    size_t n;
    char name[MAX_COLUMNS][MAX_NAME];
} Header;

/* Read one RFC 4180 header line of FH into H (quoted fields may hold commas,
 * doubled quotes and line breaks); 0 on success. */
static int read_header(FILE *fh, Header *h)
{
    int c, quoted = 0, fresh = 1;
    size_t len = 0;
    h->n = 0;
    while ((c = fgetc(fh)) != EOF) {
        if (quoted) {
            if (c == '"') {
                c = fgetc(fh);
                if (c != '"') {
                    quoted = 0;
                    if (c == EOF)
                        break;
                    ungetc(c, fh);
                    continue;
                }
            }
        } else if (c == '"' && fresh) {
            quoted = 1;
            fresh = 0;
            continue;
        } else if (c == ',' || c == '\n' || c == '\r') {
            int next;
            if (h->n == MAX_COLUMNS)
                return 1;
            h->name[h->n++][len] = '\0';
            len = 0;
            fresh = 1;
            if (c == ',')
                continue;
            if (c == '\r' && (next = fgetc(fh)) != '\n' && next != EOF)
                ungetc(next, fh);
            return 0;
        }
        fresh = 0;
        if (h->n == MAX_COLUMNS || len + 1 == MAX_NAME)
            return 1;
        h->name[h->n][len++] = (char)c;
    }
    return 1; /* no complete header line */
}

static double magnitude(double x) { return x < 0 ? -x : x; }

/* Compare TRACE (ROWS rows of WIDTH outputs, row k at t = k STEP) with the
 * reference file PATH for every output whose NAMES entry is set; prints one
 * line per signal and PASS or FAIL. Returns 0 (pass), 1 (fail) or 2 (the
 * reference does not fit the loop). */
static int compare_trace(const char *path, const double *trace, long rows, size_t width,
                         char *const *names, double step, double tol)
{
    static Header h;
    static char line[1 << 16];
    int column[MAX_COLUMNS]; /* the reference column of each output, or -1 */
    double dev[MAX_COLUMNS], lo[MAX_COLUMNS], hi[MAX_COLUMNS], value[MAX_COLUMNS];
    int time_col = -1, failed = 0;
    size_t c, j, used = 0;
    long n_rows = 0;
    FILE *fh = fopen(path, "r");
    if (!fh || read_header(fh, &h)) {
        fprintf(stderr, "loop: cannot read the CSV header of %s\n", path);
        return 2;
    }
    for (j = 0; j < h.n; j++)
        if (strcmp(h.name[j], "time") == 0 && time_col < 0)
            time_col = (int)j;
    for (c = 0; c < width; c++) {
        column[c] = -1;
        for (j = 0; names[c] && j < h.n && column[c] < 0; j++)
            if (strcmp(h.name[j], names[c]) == 0)
                column[c] = (int)j;
        if (names[c] && column[c] < 0) {
            fprintf(stderr, "loop: %s has no column %s\n", path, names[c]);
            return 2;
        }
        used += column[c] >= 0;
        dev[c] = lo[c] = hi[c] = 0.0;
    }
    if (time_col < 0 || !used) {
        fprintf(stderr, "loop: %s needs a time column and a column of a named output "
                "(@i.vr=NAME)\n", path);
        return 2;
    }
    while (fgets(line, sizeof line, fh)) {
        char *p = line;
        if (line[0] == '\n' || line[0] == '\r')
            continue;
        for (j = 0; j < h.n; j++) {
            char *end;
            value[j] = strtod(p, &end);
            if (end == p || (*end != ',' && j + 1 < h.n)) {
                fprintf(stderr, "loop: %s: row %ld is not %zu numbers\n", path, n_rows + 1,
                        h.n);
                return 2;
            }
            p = end + 1;
        }
        double t = value[time_col];
        long k = (long)(t / step + 0.5);
        if (t < 0 || k > rows - 1 || magnitude(t - (double)k * step) > 1e-9 * step) {
            fprintf(stderr, "loop: %s: time %.17g is not one of the loop's points 0, %g, ..., "
                    "%.17g\n", path, t, step, (double)(rows - 1) * step);
            return 2;
        }
        for (c = 0; c < width; c++) {
            if (column[c] < 0)
                continue;
            double ref = value[column[c]], ours = trace[(size_t)k * width + c];
            double d = (ours == ref || (ours != ours && ref != ref)) ? 0.0 : magnitude(ours - ref);
            if (d != d)
                d = HUGE_VAL; /* NaN on one side only */
            if (d > dev[c])
                dev[c] = d;
            if (!n_rows || ref < lo[c])
                lo[c] = ref;
            if (!n_rows || ref > hi[c])
                hi[c] = ref;
        }
        n_rows++;
    }
    fclose(fh);
    if (!n_rows) {
        fprintf(stderr, "loop: %s has no rows\n", path);
        return 2;
    }
    printf("%-24s %12s %12s %10s\n", "signal", "max |dev|", "range", "dev/range");
    for (c = 0; c < width; c++) {
        if (column[c] < 0)
            continue;
        double scale = hi[c] - lo[c];
        if (scale == 0)
            scale = magnitude(hi[c]) > magnitude(lo[c]) ? magnitude(hi[c]) : magnitude(lo[c]);
        if (scale == 0)
            scale = 1.0;
        int bad = !(dev[c] <= tol * scale);
        failed += bad;
        printf("%-24s %12.3e %12.6g %10.3e%s\n", names[c], dev[c], hi[c] - lo[c],
               dev[c] / scale, bad ? "  FAIL" : "");
    }
    if (failed)
        printf("FAIL: %d of %zu signals deviate by more than %g of their range (%ld rows of "
               "%s)\n", failed, used, tol, n_rows, path);
    else
        printf("PASS: %zu signals within %g of their range (%ld rows of %s)\n", used, tol,
               n_rows, path);
    return failed ? 1 : 0;
}

#endif /* COMPARE_H */
