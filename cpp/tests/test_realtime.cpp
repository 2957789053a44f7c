// ctest: the runtime's real-time parts. The fixed-rate loop's tick (loop_tick.hpp): on
// schedule it sleeps to the tick; after a stall it resumes from now, one tick at a time,
// instead of bursting the missed ticks. The priority-inheritance mutex (pi_mutex.hpp): an
// ordinary thread holding it runs at the priority of the SCHED_FIFO thread waiting for it.
#include <pthread.h>
#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mutex>
#include <thread>
#include <utility>

#include "cartpush/loop_tick.hpp"
#include "cartpush/pi_mutex.hpp"
#include "check.hpp"

using namespace cartpush;
using clock_type = std::chrono::steady_clock;

namespace {

void test_on_schedule_it_sleeps_to_the_tick() {
  const auto period = std::chrono::nanoseconds(2000000);  // 2 ms
  auto next = clock_type::now() + period;
  const auto due = next;
  const TickEnd tick = wait_next_tick(next, period);
  CHECK(clock_type::now() >= due && next == due);  // not before the tick; the schedule kept
  CHECK(tick.late_us >= 0.0 && !tick.missed);
}

void test_after_a_stall_it_resumes_from_now() {
  const auto period = std::chrono::nanoseconds(1000000);  // 1 ms
  auto next = clock_type::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a 20 ms stall: 20 ticks missed
  const auto before = clock_type::now();
  const TickEnd tick = wait_next_tick(next, period);
  CHECK(tick.missed && tick.late_us >= 20000.0);  // reported
  CHECK(next >= before);  // the schedule restarts from now, not from the missed ticks
  // The next ticks are a period apart again: five of them end five periods on, not at once.
  const auto resumed = next;
  for (int k = 0; k < 5; ++k) {
    next += period;
    wait_next_tick(next, period);
  }
  CHECK(clock_type::now() >= resumed + 5 * period);
}

bool run_fifo(int priority) {
  sched_param p{};
  p.sched_priority = priority;
  return pthread_setschedparam(pthread_self(), SCHED_FIFO, &p) == 0;
}

// The scheduling priority the kernel runs thread `tid` of this process at now, as
// /proc/self/task/TID/stat's field 18 gives it: 20 for an ordinary thread at nice 0,
// -1 - p for one at SCHED_FIFO priority p, inherited priorities included.
int effective_priority(pid_t tid) {
  char path[64];
  std::snprintf(path, sizeof path, "/proc/self/task/%d/stat", static_cast<int>(tid));
  std::FILE* f = std::fopen(path, "r");
  if (f == nullptr) return 1000;
  char line[1024] = {0};
  const size_t n = std::fread(line, 1, sizeof line - 1, f);
  std::fclose(f);
  line[n] = 0;
  const char* p = std::strrchr(line, ')');  // the command name may hold spaces
  if (p == nullptr) return 1000;
  int field = 2, priority = 1000;
  for (const char* c = p + 1; *c; ++c) {
    if (*c == ' ' && ++field == 18) {
      priority = std::atoi(c + 1);
      break;
    }
  }
  return priority;
}

// An ordinary thread holds the mutex; a SCHED_FIFO 50 thread asks for it. Returns the
// priority the holder ran at before, and meanwhile (waiting up to 0.5 s for it to rise).
template <class Mutex>
std::pair<int, int> holder_priority_while_a_fifo_thread_waits() {
  Mutex m;
  std::atomic<bool> holding{false}, release{false};
  std::atomic<pid_t> holder{0};
  std::thread low([&] {
    holder = static_cast<pid_t>(syscall(SYS_gettid));
    std::lock_guard<Mutex> lock(m);
    holding = true;
    while (!release) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  });
  while (!holding) std::this_thread::yield();
  const int before = effective_priority(holder);
  std::thread high([&] {
    run_fifo(50);
    m.lock();
    m.unlock();
  });
  int priority = effective_priority(holder);
  for (int k = 0; k < 250 && priority != -51; ++k) {
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
    priority = effective_priority(holder);
  }
  release = true;
  high.join();
  low.join();
  return {before, priority};
}

void test_the_pi_mutex_lends_the_waiters_priority_to_the_holder() {
  if (!run_fifo(1)) {  // the FIFO waiter needs root or CAP_SYS_NICE
    std::printf("test_realtime: no SCHED_FIFO here (needs root or CAP_SYS_NICE): not demonstrated\n");
    CHECK(false);
    return;
  }
  sched_param normal{};
  pthread_setschedparam(pthread_self(), SCHED_OTHER, &normal);
  const auto plain = holder_priority_while_a_fifo_thread_waits<std::mutex>();
  const auto inherited = holder_priority_while_a_fifo_thread_waits<PiMutex>();
  std::printf("test_realtime: the holder ran at priority %d (before: %d) with a plain mutex, %d (before: %d) with PiMutex\n",
              plain.second, plain.first, inherited.second, inherited.first);
  CHECK(plain.first >= 0 && plain.second == plain.first);  // a plain mutex: still an ordinary thread
  CHECK(inherited.first >= 0 && inherited.second == -51);  // PiMutex: at SCHED_FIFO 50 until it lets go
}

}  // namespace

int main() {
  test_on_schedule_it_sleeps_to_the_tick();
  test_after_a_stall_it_resumes_from_now();
  test_the_pi_mutex_lends_the_waiters_priority_to_the_holder();
  return cartpush::test::finish("test_realtime");
}
