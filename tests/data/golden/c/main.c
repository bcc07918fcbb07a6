/* main.c: example use of the pp_output_ism controller (design "pp_output_ism").
 *
 *
 *     pp_output_ism_example [-r] INPUT.csv [OUTPUT.csv]
 *
 * INPUT.csv: one row per sample k (time k * 0.001 s), 30 comma-separated
 * numbers: the 12 measurements [P, V, Theta, omega] then the 18 references
 * [P_d, P_d', P_d'', P_d''', P_d'''' (3 each), psi_d, psi_d', psi_d'']. A first row that
 * does not start with a number is a header; lines starting with '#' are skipped.
 * OUTPUT.csv (stdout by default): t,status,u_col,u_lon,u_lat,u_ped per sample. On a
 * guard status the example holds the last valid command (zeros before the first one):
 * what to do then is the flight software's decision, not the controller's.
 * -r paces the loop in real time, one sample every PP_OUTPUT_ISM_SAMPLE_TIME (example_clock.c:
 * POSIX clock_nanosleep; not supported elsewhere); without it the file is replayed as fast
 * as possible. ISO C99 otherwise: the clock is the only platform-specific part.
 */
#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "pp_output_ism.h"
#include "example_clock.h"

#define N_COLUMNS (PP_OUTPUT_ISM_N_MEAS + PP_OUTPUT_ISM_N_REF)
#define LINE_MAX_CHARS 8192

/* Parse n comma-separated numbers from line into v. Returns 0, or -1 on a malformed row. */
static int parse_row(const char *line, double *v, int n)
{
    const char *p = line;
    char *end;
    int i;
    for (i = 0; i < n; ++i) {
        errno = 0;
        v[i] = strtod(p, &end);
        if (end == p || errno == ERANGE) {
            return -1;
        }
        p = end;
        while (*p == ' ' || *p == '\t') {
            ++p;
        }
        if (i < n - 1) {
            if (*p != ',') {
                return -1;
            }
            ++p;
        }
    }
    while (*p == ' ' || *p == '\t' || *p == '\r' || *p == '\n') {
        ++p;
    }
    return *p == '\0' ? 0 : -1;
}

int main(int argc, char **argv)
{
    pp_output_ism_state state;
    pp_output_ism_meas meas;
    pp_output_ism_ref ref;
    pp_output_ism_out out;
    double row[N_COLUMNS];
    double u_hold[PP_OUTPUT_ISM_N_U] = {0.0};
    char line[LINE_MAX_CHARS];
    const char *in_path = 0, *out_path = 0;
    FILE *in, *out_file = stdout;
    int realtime = 0, argi, status, i, rc = 0;
    long lineno = 0, k = 0;

    for (argi = 1; argi < argc; ++argi) {
        if (strcmp(argv[argi], "-r") == 0) {
            realtime = 1;
        } else if (in_path == 0) {
            in_path = argv[argi];
        } else if (out_path == 0) {
            out_path = argv[argi];
        } else {
            in_path = 0;
            break;
        }
    }
    if (in_path == 0) {
        fprintf(stderr, "usage: %s [-r] INPUT.csv [OUTPUT.csv]\n", argv[0]);
        return 1;
    }
    if (realtime && pp_output_ism_example_clock_start() != 0) {
        fprintf(stderr, "%s: -r not supported: no real-time clock on this platform (example_clock.c)\n", argv[0]);
        return 1;
    }
    in = fopen(in_path, "r");
    if (in == 0) {
        fprintf(stderr, "%s: cannot open %s\n", argv[0], in_path);
        return 1;
    }
    if (out_path != 0) {
        out_file = fopen(out_path, "w");
        if (out_file == 0) {
            fprintf(stderr, "%s: cannot open %s for writing\n", argv[0], out_path);
            fclose(in);
            return 1;
        }
    }

    pp_output_ism_init(&state);
    fprintf(out_file, "t,status,u_col,u_lon,u_lat,u_ped\n");
    while (fgets(line, sizeof line, in) != 0) {
        ++lineno;
        if (strchr(line, '\n') == 0 && !feof(in)) {
            fprintf(stderr, "%s:%ld: line longer than %d characters\n", in_path, lineno, LINE_MAX_CHARS - 1);
            rc = 2;
            break;
        }
        if (line[0] == '#' || line[0] == '\n' || line[0] == '\r' || line[0] == '\0') {
            continue;
        }
        if (parse_row(line, row, N_COLUMNS) != 0) {
            if (k == 0 && lineno == 1) {
                continue; /* header */
            }
            fprintf(stderr, "%s:%ld: expected %d comma-separated numbers\n", in_path, lineno, N_COLUMNS);
            rc = 2;
            break;
        }
        for (i = 0; i < 3; ++i) {
            meas.P[i] = (double)row[0 + i];
        }
        for (i = 0; i < 3; ++i) {
            meas.V[i] = (double)row[3 + i];
        }
        for (i = 0; i < 3; ++i) {
            meas.Theta[i] = (double)row[6 + i];
        }
        for (i = 0; i < 3; ++i) {
            meas.omega[i] = (double)row[9 + i];
        }
        for (i = 0; i < 15; ++i) {
            ref.P_d[i / 3][i % 3] = (double)row[12 + i];
        }
        for (i = 0; i < 3; ++i) {
            ref.psi_d[i] = (double)row[27 + i];
        }

        if (realtime) {
            pp_output_ism_example_clock_wait(PP_OUTPUT_ISM_SAMPLE_TIME);
        }
        status = pp_output_ism_step(&state, &meas, &ref, &out);
        if (status == PP_OUTPUT_ISM_STATUS_OK) {
            for (i = 0; i < PP_OUTPUT_ISM_N_U; ++i) {
                u_hold[i] = (double)out.u_c[i];
            }
        }
        fprintf(out_file, "%.17g,%d", (double)k * PP_OUTPUT_ISM_SAMPLE_TIME, status);
        for (i = 0; i < PP_OUTPUT_ISM_N_U; ++i) {
            fprintf(out_file, ",%.17g", u_hold[i]);
        }
        fputc('\n', out_file);
        ++k;
    }
    if (ferror(in)) {
        fprintf(stderr, "%s: read error\n", in_path);
        rc = 1;
    }
    fclose(in);
    if (out_file != stdout && fclose(out_file) != 0) {
        fprintf(stderr, "%s: cannot write %s\n", argv[0], out_path);
        rc = 1;
    }
    return rc;
}
