// The end of one tick of a fixed-rate loop (the runtime's control and bus loops).
#pragma once

#include <time.h>

#include <cerrno>
#include <chrono>

namespace cartpush {

struct TickEnd {
  bool missed;     // the tick's work ran past `next`
  double late_us;  // how late the loop is: after the sleep, or behind when it resumed
};

// Sleeps until `next` (absolute, CLOCK_MONOTONIC). A loop more than a period behind (a stall)
// resumes its schedule from now, without sleeping, instead of running the missed ticks back
// to back: a burst of ticks on one stale measurement is worse than the gap, and at a
// real-time priority it would hold every other thread off meanwhile.
inline TickEnd wait_next_tick(std::chrono::steady_clock::time_point& next, std::chrono::nanoseconds period) {
  using clock = std::chrono::steady_clock;
  const auto now = clock::now();
  if (now - next > period) {
    const double behind = std::chrono::duration<double, std::micro>(now - next).count();
    next = now;
    return {true, behind};
  }
  const auto ns = std::chrono::duration_cast<std::chrono::nanoseconds>(next.time_since_epoch()).count();
  const timespec ts{static_cast<time_t>(ns / 1000000000), static_cast<long>(ns % 1000000000)};
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
  return {now > next, std::chrono::duration<double, std::micro>(clock::now() - next).count()};
}

}  // namespace cartpush
