// A mutex with priority inheritance, for data the runtime's real-time loops share with
// ordinary threads (the planner in Python reading the state and handing in plans).
#pragma once

#include <pthread.h>

#include <stdexcept>

namespace cartpush {

// A plain mutex lets an ordinary thread that holds it be preempted by any busier thread while
// a SCHED_FIFO loop waits for it (priority inversion, unbounded). With PTHREAD_PRIO_INHERIT the
// holder runs at the waiter's priority until it lets go. BasicLockable: std::lock_guard works.
class PiMutex {
 public:
  PiMutex() {
    pthread_mutexattr_t attr;
    pthread_mutexattr_init(&attr);
    const int r = pthread_mutexattr_setprotocol(&attr, PTHREAD_PRIO_INHERIT);
    if (r == 0) pthread_mutex_init(&m_, &attr);
    pthread_mutexattr_destroy(&attr);
    if (r != 0) throw std::runtime_error("priority-inheritance mutexes are not supported here");
  }
  ~PiMutex() { pthread_mutex_destroy(&m_); }
  PiMutex(const PiMutex&) = delete;
  PiMutex& operator=(const PiMutex&) = delete;
  void lock() { pthread_mutex_lock(&m_); }
  void unlock() { pthread_mutex_unlock(&m_); }
  bool try_lock() { return pthread_mutex_trylock(&m_) == 0; }

 private:
  pthread_mutex_t m_;
};

}  // namespace cartpush
