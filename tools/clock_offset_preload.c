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
 * The kernel's own CLOCK_REALTIME stays the true one, so a deadline a process computes on
 * the shifted clock and hands to the kernel (pthread_cond_timedwait(3p) and its kin below,
 * clock_nanosleep(2) with TIMER_ABSTIME) would fire CLOCK_OFFSET_NS late (or early): an rclpy
 * timer at 40 Hz fired twice in 3 s with the offset at +1.5 s (Fast DDS's wait set waits on
 * such a deadline). On a real computer the kernel and the processes share the one wrong
 * clock; here those deadlines are moved back by the offset before they reach the kernel.
 * Not covered: timerfd_settime(2) and timer_settime(2) with absolute CLOCK_REALTIME times.
 *
 * (libfaketime does this and more, but is a distribution package, not on the registries
 * `make test` installs from.)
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
#include <pthread.h>
#include <semaphore.h>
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

static void shift_by(struct timespec *ts, long long by)
{
    long long ns = (long long)ts->tv_sec * 1000000000LL + ts->tv_nsec + by;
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
        shift_by(ts, offset_ns);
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

/* ---- absolute deadlines on CLOCK_REALTIME: from the shifted clock back to the kernel's ---- */

static struct timespec on_kernel_clock(const struct timespec *deadline)
{
    if (!real_clock_gettime)
        clock_offset_init();
    struct timespec ts = *deadline;
    shift_by(&ts, -offset_ns);
    return ts;
}

#define NEXT(name) ((__typeof__(&name))dlsym(RTLD_NEXT, #name))

/* glibc (>= 2.25, nptl/pthread_cond_wait.c) keeps a condition variable's clock in bit 1 of
 * __data.__wrefs (__PTHREAD_COND_CLOCK_MONOTONIC_MASK); there is no API to read it, and
 * CPython's own condition variables are on CLOCK_MONOTONIC. */
static int cond_on_realtime(pthread_cond_t *cond)
{
    return (__atomic_load_n(&cond->__data.__wrefs, __ATOMIC_RELAXED) & 2u) == 0;
}

int pthread_cond_timedwait(pthread_cond_t *restrict cond, pthread_mutex_t *restrict mutex,
                           const struct timespec *restrict abstime)
{
    static __typeof__(&pthread_cond_timedwait) real;
    if (!real)
        real = NEXT(pthread_cond_timedwait);
    if (!cond_on_realtime(cond))
        return real(cond, mutex, abstime);
    struct timespec ts = on_kernel_clock(abstime);
    return real(cond, mutex, &ts);
}

int pthread_cond_clockwait(pthread_cond_t *restrict cond, pthread_mutex_t *restrict mutex,
                           clockid_t clock, const struct timespec *restrict abstime)
{
    static __typeof__(&pthread_cond_clockwait) real;
    if (!real)
        real = NEXT(pthread_cond_clockwait);
    if (clock != CLOCK_REALTIME)
        return real(cond, mutex, clock, abstime);
    struct timespec ts = on_kernel_clock(abstime);
    return real(cond, mutex, clock, &ts);
}

int pthread_mutex_timedlock(pthread_mutex_t *restrict mutex, const struct timespec *restrict abstime)
{
    static __typeof__(&pthread_mutex_timedlock) real;
    if (!real)
        real = NEXT(pthread_mutex_timedlock);
    struct timespec ts = on_kernel_clock(abstime);
    return real(mutex, &ts);
}

int pthread_mutex_clocklock(pthread_mutex_t *restrict mutex, clockid_t clock,
                            const struct timespec *restrict abstime)
{
    static __typeof__(&pthread_mutex_clocklock) real;
    if (!real)
        real = NEXT(pthread_mutex_clocklock);
    if (clock != CLOCK_REALTIME)
        return real(mutex, clock, abstime);
    struct timespec ts = on_kernel_clock(abstime);
    return real(mutex, clock, &ts);
}

int sem_timedwait(sem_t *restrict sem, const struct timespec *restrict abstime)
{
    static __typeof__(&sem_timedwait) real;
    if (!real)
        real = NEXT(sem_timedwait);
    struct timespec ts = on_kernel_clock(abstime);
    return real(sem, &ts);
}

int sem_clockwait(sem_t *restrict sem, clockid_t clock, const struct timespec *restrict abstime)
{
    static __typeof__(&sem_clockwait) real;
    if (!real)
        real = NEXT(sem_clockwait);
    if (clock != CLOCK_REALTIME)
        return real(sem, clock, abstime);
    struct timespec ts = on_kernel_clock(abstime);
    return real(sem, clock, &ts);
}

int clock_nanosleep(clockid_t clock, int flags, const struct timespec *request,
                    struct timespec *remain)
{
    static __typeof__(&clock_nanosleep) real;
    if (!real)
        real = NEXT(clock_nanosleep);
    if (clock != CLOCK_REALTIME || !(flags & TIMER_ABSTIME))
        return real(clock, flags, request, remain);
    struct timespec ts = on_kernel_clock(request);
    return real(clock, flags, &ts, remain);
}
