#include "cartpush/can/can_bus.hpp"

#include <linux/can/raw.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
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
    // Never a blocking read: a second reader of the same descriptor (simulated motors handed
    // between their own thread and a host's cycle) may take the frame the poll announced, and a
    // blocking read would then wait, holding whatever its caller holds, for a frame that may
    // never come. The frame gone, wait on until the deadline.
    ssize_t n;
    for (;;) {
      n = is_socket_ ? ::recv(fd_, &f, sizeof f, MSG_DONTWAIT) : ::read(fd_, &f, sizeof f);
      if (n < 0 && errno == EINTR) continue;
      if (n < 0 && errno == ENOTSOCK && is_socket_) {
        is_socket_ = false;  // not a socket (a pipe): plain reads from now on
        continue;
      }
      break;
    }
    if (n < 0 && (errno == EAGAIN || errno == EWOULDBLOCK)) continue;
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

void CanBus::point_at(can_frame* base, int n) {
  for (int i = 0; i < n; ++i) {
    iov_[i] = {&base[i], sizeof(can_frame)};
    msgs_[i] = {};
    msgs_[i].msg_hdr.msg_iov = &iov_[i];
    msgs_[i].msg_hdr.msg_iovlen = 1;
  }
}

int CanBus::send_many(const can_frame* frames, int n, char* sent) {
  int ok = 0;
  if (!batched_ || !is_socket_) {
    for (int i = 0; i < n; ++i) ok += (sent[i] = send(frames[i]) ? 1 : 0);
    return ok;
  }
  for (int i = 0; i < n;) {
    const int m = std::min(n - i, kMaxBatch);
    point_at(const_cast<can_frame*>(frames + i), m);  // sendmmsg only reads them
    const int r = ::sendmmsg(fd_, msgs_, static_cast<unsigned>(m), MSG_DONTWAIT | MSG_NOSIGNAL);
    if (r > 0) {
      for (int j = 0; j < r; ++j) sent[i + j] = 1;
      counters_.tx_frames += static_cast<uint64_t>(r);
      ok += r, i += r;
      continue;
    }
    if (errno == EINTR) continue;
    if (errno == ENOTSOCK) {  // not a socket: frame by frame
      is_socket_ = false;
      for (; i < n; ++i) ok += (sent[i] = send(frames[i]) ? 1 : 0);
      break;
    }
    sent[i] = 0;  // this frame was refused (a full queue): counted, and the rest still tried
    ++counters_.tx_errors;
    if (errno == ENOBUFS || errno == EAGAIN || errno == EWOULDBLOCK) ++counters_.tx_full;
    ++i;
  }
  return ok;
}

int CanBus::receive_many(can_frame* out, int max, int64_t timeout_us) {
  if (!batched_) return receive(out[0], timeout_us);
  if (timeout_us > 0) {
    pollfd p{fd_, POLLIN, 0};
    timespec ts{static_cast<time_t>(timeout_us / 1000000), static_cast<long>((timeout_us % 1000000) * 1000)};
    int r;
    do {
      r = ::ppoll(&p, 1, &ts, nullptr);
    } while (r < 0 && errno == EINTR);
    if (r == 0) return 0;
    if (r < 0 || !(p.revents & POLLIN)) {
      ++counters_.rx_errors;
      return -1;
    }
  }
  const int m = std::min(max, kMaxBatch);
  point_at(out, m);
  int r;
  do {
    r = ::recvmmsg(fd_, msgs_, static_cast<unsigned>(m), MSG_DONTWAIT, nullptr);
  } while (r < 0 && errno == EINTR);
  if (r < 0) {
    if (errno == EAGAIN || errno == EWOULDBLOCK) return 0;
    ++counters_.rx_errors;
    return -1;
  }
  if (r == 0) {  // end of file
    peer_closed_ = true;
    ++counters_.rx_errors;
    return -1;
  }
  int kept = 0;
  for (int i = 0; i < r; ++i) {
    if (msgs_[i].msg_len != sizeof(can_frame)) {
      if (msgs_[i].msg_len == 0) peer_closed_ = true;
      ++counters_.rx_errors;
      continue;
    }
    if (!passes(out[i])) {
      ++counters_.rx_filtered;
      continue;
    }
    ++counters_.rx_frames;
    if (kept != i) out[kept] = out[i];
    ++kept;
  }
  return kept;
}

int CanBus::drain() {
  can_frame f;
  int n = 0;
  while (receive(f, 0) == 1) ++n;
  return n;
}

}  // namespace cartpush::can
