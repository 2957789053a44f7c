#include "cartpush/can/can_bus.hpp"

#include <linux/can/raw.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>

namespace cartpush::can {

CanBus::CanBus(int fd, bool owns) : fd_(fd), owns_(owns) {}

CanBus::~CanBus() {
  if (owns_ && fd_ >= 0) ::close(fd_);
}

bool CanBus::send(const can_frame& f) {
  // Never blocks: a CAN_RAW socket whose interface queue is full fails with ENOBUFS (a loaded
  // or disturbed bus, a bus-off controller), one whose socket buffer is full would block the
  // bus thread for good; both are a frame not sent, counted, whose reply is then missed.
  ssize_t n;
  for (;;) {
    n = is_socket_ ? ::send(fd_, &f, sizeof f, MSG_DONTWAIT | MSG_NOSIGNAL) : ::write(fd_, &f, sizeof f);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == ENOTSOCK && is_socket_) {
      is_socket_ = false;  // not a socket (a pipe): plain writes from now on
      continue;
    }
    break;
  }
  if (n != static_cast<ssize_t>(sizeof f)) {
    ++counters_.tx_errors;
    if (n < 0 && (errno == ENOBUFS || errno == EAGAIN || errno == EWOULDBLOCK)) ++counters_.tx_full;
    return false;
  }
  ++counters_.tx_frames;
  return true;
}

void CanBus::set_receive_filter(uint32_t can_id, uint32_t mask) {
  filtered_ = true;
  filter_id_ = can_id & CAN_SFF_MASK;
  filter_mask_ = mask & CAN_SFF_MASK;
  int domain = 0;
  socklen_t len = sizeof domain;
  if (::getsockopt(fd_, SOL_SOCKET, SO_DOMAIN, &domain, &len) == 0 && domain == AF_CAN) {
    // Standard data frames only: the EFF and RTR bits must be clear.
    can_filter k{filter_id_, filter_mask_ | CAN_EFF_FLAG | CAN_RTR_FLAG};
    ::setsockopt(fd_, SOL_CAN_RAW, CAN_RAW_FILTER, &k, sizeof k);
  }
}

bool CanBus::passes(const can_frame& f) const {
  if (!filtered_) return true;
  if (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG)) return false;
  return (f.can_id & filter_mask_) == (filter_id_ & filter_mask_);
}

int CanBus::receive(can_frame& f, int64_t timeout_us) {
  using clock = std::chrono::steady_clock;
  const auto deadline = clock::now() + std::chrono::microseconds(timeout_us < 0 ? 0 : timeout_us);
  for (;;) {
    int64_t left = timeout_us < 0 ? -1 : std::chrono::duration_cast<std::chrono::microseconds>(deadline - clock::now()).count();
    if (timeout_us >= 0 && left < 0) left = 0;
    pollfd p{fd_, POLLIN, 0};
    // poll has millisecond resolution; ppoll takes a timespec.
    timespec ts{static_cast<time_t>(left / 1000000), static_cast<long>((left % 1000000) * 1000)};
    int r;
    do {
      r = ::ppoll(&p, 1, left < 0 ? nullptr : &ts, nullptr);
    } while (r < 0 && errno == EINTR);
    if (r == 0) return 0;
    if (r < 0 || !(p.revents & POLLIN)) {
      ++counters_.rx_errors;
      return -1;
    }
    const ssize_t n = ::read(fd_, &f, sizeof f);
    if (n == 0) peer_closed_ = true;
    if (n != static_cast<ssize_t>(sizeof f)) {
      ++counters_.rx_errors;
      return -1;
    }
    if (passes(f)) {
      ++counters_.rx_frames;
      return 1;
    }
    ++counters_.rx_filtered;  // and wait on for a frame that passes
  }
}

int CanBus::drain() {
  can_frame f;
  int n = 0;
  while (receive(f, 0) == 1) ++n;
  return n;
}

}  // namespace cartpush::can
