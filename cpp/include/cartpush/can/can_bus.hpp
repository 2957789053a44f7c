// A CAN bus over a file descriptor of `struct can_frame`s: a SocketCAN CAN_RAW socket on a
// robot, one end of socketpair(AF_UNIX, SOCK_SEQPACKET) in tests (message boundaries kept,
// one frame per read/write either way). Opening a real interface is open_socketcan().
#pragma once

#include <cstdint>
#include <string>

#include <linux/can.h>
#include <sys/socket.h>
#include <sys/uio.h>

namespace cartpush::can {

struct BusCounters {
  uint64_t tx_frames = 0, rx_frames = 0;
  uint64_t tx_errors = 0;  // write failed or short
  uint64_t tx_full = 0;    // of those, the queue was full (ENOBUFS, EAGAIN): the frame was dropped
  uint64_t rx_errors = 0;  // read failed or a frame of the wrong size
  uint64_t rx_filtered = 0;  // frames that did not pass the receive filter, dropped
};

class CanBus {
 public:
  // Takes ownership of fd when `owns` (closed in the destructor).
  CanBus(int fd, bool owns);
  ~CanBus();
  CanBus(const CanBus&) = delete;
  CanBus& operator=(const CanBus&) = delete;

  bool send(const can_frame& f);
  // Sends frames[0..n): in one system call (sendmmsg) where the socket takes them all;
  // sent[i] says which went (a frame the bus refused is counted, the rest are still tried).
  int send_many(const can_frame* frames, int n, char* sent);
  // Waits up to timeout_us for a frame (one poll), then takes every frame queued, up to `max`
  // (recvmmsg): those that pass the receive filter, in order, into out. Returns how many; 0
  // when none came (or only filtered ones), -1 on an error (counted). timeout_us 0: no wait.
  int receive_many(can_frame* out, int max, int64_t timeout_us);
  // Off: one system call a frame (the driver as it was: benchmarks/can_bus.py compares).
  void set_batched(bool on) { batched_ = on; }
  static constexpr int kMaxBatch = 64;
  // Waits up to timeout_us for one frame that passes the receive filter: 1 received,
  // 0 timed out, -1 error (counted).
  int receive(can_frame& f, int64_t timeout_us);
  // Receive only standard data frames with (id & mask) == (can_id & mask); everything else
  // (other ids, extended, remote and error frames) is dropped and counted. On a SocketCAN
  // socket the kernel filters as well (CAN_RAW_FILTER), so other traffic never wakes us.
  void set_receive_filter(uint32_t can_id, uint32_t mask);
  // Reads and drops whatever is queued (stale replies from a timed-out cycle).
  int drain();

  // The other end of a socket bus has closed (read at end of file): nothing will come again.
  // A SocketCAN interface never reports this; a socketpair or Unix-socket bus does.
  bool peer_closed() const { return peer_closed_; }

  const BusCounters& counters() const { return counters_; }
  int fd() const { return fd_; }

 private:
  bool passes(const can_frame& f) const;
  int fd_;
  bool owns_;
  bool filtered_ = false;
  bool is_socket_ = true;  // until a send says ENOTSOCK
  bool batched_ = true;
  // recvmmsg's and sendmmsg's headers, preallocated: no allocation per cycle
  mmsghdr msgs_[kMaxBatch];
  iovec iov_[kMaxBatch];
  // Points msgs_[0..n) at frames (out of order: `base`), sizeof(can_frame) each.
  void point_at(can_frame* base, int n);
  bool peer_closed_ = false;
  uint32_t filter_id_ = 0, filter_mask_ = 0;
  BusCounters counters_;
};

// Opens and binds a CAN_RAW socket on `ifname` (e.g. "can0"); throws std::runtime_error
// naming the interface and the errno text. Needs AF_CAN in the kernel: exercised only on a
// robot (the development and CI machines have no AF_CAN and no vcan).
int open_socketcan(const std::string& ifname);

}  // namespace cartpush::can
