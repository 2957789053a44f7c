// ctest: the fixed-rate loop's tick (loop_tick.hpp): on schedule it sleeps to the tick; after
// a stall it resumes from now, one tick at a time, instead of bursting the missed ticks.
#include <chrono>
#include <thread>

#include "cartpush/loop_tick.hpp"
#include "check.hpp"

using namespace cartpush;
using clock_type = std::chrono::steady_clock;

namespace {

void test_on_schedule_it_sleeps_to_the_tick() {
  const auto period = std::chrono::nanoseconds(2000000);  // 2 ms
  auto next = clock_type::now() + period;
  const auto due = next;
  const double late = wait_next_tick(next, period);
  CHECK(clock_type::now() >= due && next == due);  // not before the tick; the schedule kept
  CHECK(late >= 0.0);
}

void test_after_a_stall_it_resumes_from_now() {
  const auto period = std::chrono::nanoseconds(1000000);  // 1 ms
  auto next = clock_type::now();
  std::this_thread::sleep_for(std::chrono::milliseconds(20));  // a 20 ms stall: 20 ticks missed
  const auto before = clock_type::now();
  const double late = wait_next_tick(next, period);
  CHECK(late >= 20000.0);  // reported
  CHECK(next >= before);  // the schedule restarts from now, not from the missed ticks
  // The next ticks are a period apart again: five of them end five periods on, not at once.
  const auto resumed = next;
  for (int k = 0; k < 5; ++k) {
    next += period;
    wait_next_tick(next, period);
  }
  CHECK(clock_type::now() >= resumed + 5 * period);
}

}  // namespace

int main() {
  test_on_schedule_it_sleeps_to_the_tick();
  test_after_a_stall_it_resumes_from_now();
  return cartpush::test::finish("test_loop_tick");
}
