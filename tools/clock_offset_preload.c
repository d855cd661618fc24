/*
 * A host whose wall clock is off: LD_PRELOAD this into every process of one test-bed host.
 *
 * Adds CLOCK_OFFSET_NS (environment, signed nanoseconds) to CLOCK_REALTIME and its variants
 * as libc's clock_gettime(2), gettimeofday(2), time(2) and timespec_get(3) return them. The
 * monotonic clocks are untouched, so timeouts, pacing and DDS lease durations behave. The
 * processes of that host agree with each other (one clock), and disagree with the other
 * hosts by the offset: a computer without time synchronisation. (A time namespace,
 * time_namespaces(7), cannot do this: it offsets CLOCK_MONOTONIC and CLOCK_BOOTTIME only.)
 *
 * Build: cc -shared -fPIC -O2 -o libclockoffset.so clock_offset_preload.c -ldl
 * Use:   CLOCK_OFFSET_NS=2500000000 LD_PRELOAD=$PWD/libclockoffset.so python -c 'import time; print(time.time())'
 *
 * Only calls that go through the dynamic linker are shifted (what rcutils, rclpy and
 * CPython's time module do); a program reading the vDSO or issuing the syscall directly
 * sees the true time.
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <sys/time.h>
#include <time.h>

static long long offset_ns;
static int (*real_clock_gettime)(clockid_t, struct timespec *);

__attribute__((constructor)) static void clock_offset_init(void)
{
    const char *s = getenv("CLOCK_OFFSET_NS");
    offset_ns = s ? strtoll(s, NULL, 10) : 0;
    real_clock_gettime = (int (*)(clockid_t, struct timespec *))dlsym(RTLD_NEXT, "clock_gettime");
}

static void shift(struct timespec *ts)
{
    long long ns = (long long)ts->tv_sec * 1000000000LL + ts->tv_nsec + offset_ns;
    long long sec = ns / 1000000000LL;
    long long rem = ns % 1000000000LL;
    if (rem < 0) {
        rem += 1000000000LL;
        sec -= 1;
    }
    ts->tv_sec = (time_t)sec;
    ts->tv_nsec = (long)rem;
}

int clock_gettime(clockid_t clock, struct timespec *ts)
{
    if (!real_clock_gettime)
        clock_offset_init();
    int r = real_clock_gettime(clock, ts);
    if (r == 0 && (clock == CLOCK_REALTIME || clock == CLOCK_REALTIME_COARSE
#ifdef CLOCK_TAI
                   || clock == CLOCK_TAI
#endif
                   ))
        shift(ts);
    return r;
}

int gettimeofday(struct timeval *restrict tv, void *restrict tz)
{
    (void)tz;
    struct timespec ts;
    int r = clock_gettime(CLOCK_REALTIME, &ts);
    if (r == 0) {
        tv->tv_sec = ts.tv_sec;
        tv->tv_usec = ts.tv_nsec / 1000;
    }
    return r;
}

time_t time(time_t *t)
{
    struct timespec ts;
    clock_gettime(CLOCK_REALTIME, &ts);
    if (t)
        *t = ts.tv_sec;
    return ts.tv_sec;
}

int timespec_get(struct timespec *ts, int base)
{
    if (base != TIME_UTC || clock_gettime(CLOCK_REALTIME, ts) != 0)
        return 0;
    return base;
}
