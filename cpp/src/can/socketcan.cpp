// Opening a real SocketCAN interface: the one part of the driver that needs AF_CAN.
#include <linux/can/raw.h>
#include <net/if.h>
#include <sys/ioctl.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>

#include "cartpush/can/can_bus.hpp"

namespace cartpush::can {

int open_socketcan(const std::string& ifname) {
  if (ifname.empty() || ifname.size() >= IFNAMSIZ) throw std::runtime_error("invalid CAN interface name '" + ifname + "'");
  const int fd = ::socket(PF_CAN, SOCK_RAW, CAN_RAW);
  if (fd < 0) throw std::runtime_error("cannot open a CAN socket: " + std::string(std::strerror(errno)));
  ifreq ifr{};
  std::strncpy(ifr.ifr_name, ifname.c_str(), IFNAMSIZ - 1);
  if (::ioctl(fd, SIOCGIFINDEX, &ifr) < 0) {
    const int e = errno;
    ::close(fd);
    throw std::runtime_error("CAN interface '" + ifname + "' not found: " + std::strerror(e));
  }
  sockaddr_can addr{};
  addr.can_family = AF_CAN;
  addr.can_ifindex = ifr.ifr_ifindex;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr) < 0) {
    const int e = errno;
    ::close(fd);
    throw std::runtime_error("cannot bind to CAN interface '" + ifname + "': " + std::strerror(e));
  }
  return fd;
}

}  // namespace cartpush::can
