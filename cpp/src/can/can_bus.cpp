#include "cartpush/can/can_bus.hpp"

#include <poll.h>
#include <unistd.h>

#include <cerrno>

namespace cartpush::can {

CanBus::CanBus(int fd, bool owns) : fd_(fd), owns_(owns) {}

CanBus::~CanBus() {
  if (owns_ && fd_ >= 0) ::close(fd_);
}

bool CanBus::send(const can_frame& f) {
  ssize_t n;
  do {
    n = ::write(fd_, &f, sizeof f);
  } while (n < 0 && errno == EINTR);
  if (n != static_cast<ssize_t>(sizeof f)) {
    ++counters_.tx_errors;
    return false;
  }
  ++counters_.tx_frames;
  return true;
}

int CanBus::receive(can_frame& f, int64_t timeout_us) {
  pollfd p{fd_, POLLIN, 0};
  // poll has millisecond resolution; ppoll takes a timespec.
  timespec ts{static_cast<time_t>(timeout_us / 1000000), static_cast<long>((timeout_us % 1000000) * 1000)};
  int r;
  do {
    r = ::ppoll(&p, 1, timeout_us < 0 ? nullptr : &ts, nullptr);
  } while (r < 0 && errno == EINTR);
  if (r == 0) return 0;
  if (r < 0 || !(p.revents & POLLIN)) {
    ++counters_.rx_errors;
    return -1;
  }
  const ssize_t n = ::read(fd_, &f, sizeof f);
  if (n != static_cast<ssize_t>(sizeof f)) {
    ++counters_.rx_errors;
    return -1;
  }
  ++counters_.rx_frames;
  return 1;
}

int CanBus::drain() {
  can_frame f;
  int n = 0;
  while (receive(f, 0) == 1) ++n;
  return n;
}

}  // namespace cartpush::can
