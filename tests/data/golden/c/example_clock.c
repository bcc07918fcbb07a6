/* example_clock.c: real-time pacing of the pp_output_ism example (main.c's -r), not part of the library.
 *
 *
 * POSIX (__unix__, __APPLE__): CLOCK_MONOTONIC, an absolute clock_nanosleep per sample
 * (macOS, which has no clock_nanosleep: nanosleep for what is left to the deadline).
 * Anywhere else (a bare-metal toolchain, Windows) there is no portable clock in C99: the
 * functions compile, and pp_output_ism_example_clock_start returns -1.
 */
#if (defined(__unix__) || defined(__APPLE__)) && !defined(_POSIX_C_SOURCE)
#define _POSIX_C_SOURCE 200112L
#endif

#include "example_clock.h"

#if defined(__unix__) || defined(__APPLE__)

#include <errno.h>
#include <time.h>

#define NS_PER_S 1000000000L

static struct timespec next_deadline;

static void add_seconds(struct timespec *t, double seconds)
{
    long ns = (long)(seconds * 1e9);
    t->tv_sec += (time_t)(ns / NS_PER_S);
    t->tv_nsec += ns % NS_PER_S;
    if (t->tv_nsec >= NS_PER_S) {
        t->tv_sec += 1;
        t->tv_nsec -= NS_PER_S;
    }
}

int pp_output_ism_example_clock_start(void)
{
    return clock_gettime(CLOCK_MONOTONIC, &next_deadline) == 0 ? 0 : -1;
}

void pp_output_ism_example_clock_wait(double period)
{
#if defined(__APPLE__)
    struct timespec now, left;
    if (clock_gettime(CLOCK_MONOTONIC, &now) == 0) {
        left.tv_sec = next_deadline.tv_sec - now.tv_sec;
        left.tv_nsec = next_deadline.tv_nsec - now.tv_nsec;
        if (left.tv_nsec < 0) {
            left.tv_sec -= 1;
            left.tv_nsec += NS_PER_S;
        }
        if (left.tv_sec >= 0) {
            while (nanosleep(&left, &left) != 0 && errno == EINTR) {
            }
        }
    }
#else
    while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &next_deadline, 0) == EINTR) {
    }
#endif
    add_seconds(&next_deadline, period);
}

#else /* no POSIX clock */

int pp_output_ism_example_clock_start(void)
{
    return -1;
}

void pp_output_ism_example_clock_wait(double period)
{
    (void)period;
}

#endif
