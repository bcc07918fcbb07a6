/* example_clock.h: real-time pacing of the pp_output_ism example (main.c's -r), not part of the library.
 *
 *
 * The library (pp_output_ism.h, pp_output_ism.c, pp_output_ism_law.c) reads no clock: the caller
 * calls pp_output_ism_step once every PP_OUTPUT_ISM_SAMPLE_TIME from its own timer. Only the example
 * links this file; on POSIX it uses clock_gettime and clock_nanosleep (nanosleep on macOS),
 * elsewhere (bare metal, Windows) pp_output_ism_example_clock_start reports that pacing is not
 * supported.
 */
#ifndef PP_OUTPUT_ISM_EXAMPLE_CLOCK_H
#define PP_OUTPUT_ISM_EXAMPLE_CLOCK_H

/* Start the clock: the first deadline is now. Returns 0, or -1 when this platform has no
 * clock to pace with (then -r is not supported). */
int pp_output_ism_example_clock_start(void);

/* Sleep until the current deadline (at once if it has passed), then move the deadline on by
 * period seconds: deadlines are start + k * period, so the loop does not drift. */
void pp_output_ism_example_clock_wait(double period);

#endif /* PP_OUTPUT_ISM_EXAMPLE_CLOCK_H */
