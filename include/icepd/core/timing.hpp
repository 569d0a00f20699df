// Clocks: wall time for progress, schedules and estimates; CPU time for benchmarks on a shared
// box (waiting ranks yield, so CPU time is the work done).
#pragma once

#include <sys/resource.h>

#include <chrono>

namespace icepd {

// Seconds on a monotonic clock (differences only).
inline double wall_seconds() {
  using clock = std::chrono::steady_clock;
  return std::chrono::duration<double>(clock::now().time_since_epoch()).count();
}

// User + system CPU seconds of this process.
inline double process_cpu_seconds() {
  rusage r{};
  getrusage(RUSAGE_SELF, &r);
  return static_cast<double>(r.ru_utime.tv_sec + r.ru_stime.tv_sec) +
         1e-6 * static_cast<double>(r.ru_utime.tv_usec + r.ru_stime.tv_usec);
}

} // namespace icepd
