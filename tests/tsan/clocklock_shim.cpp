// Preloaded into every process of the tsan preset's tests (LD_PRELOAD, CMakePresets.json). GCC 12's libtsan
// intercepts pthread_mutex_timedlock but not pthread_mutex_clocklock, which libstdc++ uses for
// std::timed_mutex::try_lock_until(steady_clock) -- the locks Fast DDS takes on its participant, writers and timer
// thread. TSan then never sees those locks taken, reports races between accesses made under them and "unlock of an
// unlocked mutex" on their unlock. This definition interposes libc's and waits through pthread_mutex_timedlock
// (which TSan intercepts) with the same deadline converted to CLOCK_REALTIME, so TSan sees every such lock.
#include <pthread.h>
#include <time.h>

extern "C" int pthread_mutex_clocklock(pthread_mutex_t* mutex, clockid_t clock, const struct timespec* abstime) {
  if (clock == CLOCK_REALTIME) return pthread_mutex_timedlock(mutex, abstime);
  timespec now_clock{}, now_real{};
  clock_gettime(clock, &now_clock);
  clock_gettime(CLOCK_REALTIME, &now_real);
  long long left_ns = (static_cast<long long>(abstime->tv_sec) - now_clock.tv_sec) * 1000000000LL +
                      (abstime->tv_nsec - now_clock.tv_nsec);
  if (left_ns < 0) left_ns = 0;
  const long long deadline_ns = static_cast<long long>(now_real.tv_sec) * 1000000000LL + now_real.tv_nsec + left_ns;
  const timespec deadline{static_cast<time_t>(deadline_ns / 1000000000LL), static_cast<long>(deadline_ns % 1000000000LL)};
  return pthread_mutex_timedlock(mutex, &deadline);
}
