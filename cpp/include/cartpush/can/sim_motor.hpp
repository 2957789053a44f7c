// Simulated MIT motors behind the other end of the bus: each applies the motor's impedance
// law tau = kp (p_cmd - p) + kd (v_cmd - v) + tau_ff, saturated to its own torque limit, to a
// simple inertia, and replies to every frame it receives. Faults can be injected per motor.
// With `external`, the motor has no dynamics of its own: a physics simulation (MuJoCo) sets
// its position and velocity and takes its torque through SimulatedMotorBus::exchange, at the
// simulation's rate, as a motor's own current loop runs far faster than the bus.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <thread>
#include <utility>
#include <vector>

#include "cartpush/can/can_bus.hpp"
#include "cartpush/can/mit_protocol.hpp"

namespace cartpush::can {

enum class Fault : uint8_t { kNone, kNoReply, kLateReply, kCorruptFrame, kWrongId, kErrorCode };

struct SimulatedMotor {
  uint8_t id = 1;
  MotorRange range;
  double inertia = 0.02;   // kg m^2 (rotor + link, reflected)
  double damping = 0.05;   // N m s / rad
  double torque_limit = 18.0;
  double p_min = -2.6, p_max = 2.6;  // the joint's hard stops
  double step_s = 1.0 / 500.0;       // physics advanced per command frame
  int reply_length = 8;   // 6, 7 or 8: the reply layouts of mit_protocol.hpp
  uint32_t master_id = 0;  // where replies go
  bool external = false;  // position and velocity come from a physics simulation
  // How the motor is mounted on its joint (the truth, which the host's configuration may not
  // know yet): the motor reads offset + direction * gear_ratio * p, and its torque reaches the
  // joint times direction * gear_ratio. p, v, the hard stops and inertia are the joint's.
  int direction = 1;
  double gear_ratio = 1.0, offset = 0.0;
  double temperature_c = 35.0;  // the winding's
  int temperature_offset = 0;   // the firmware's: the reply's byte is temperature - this
  // state
  double p = 0.0, v = 0.0, tau = 0.0;  // the joint's position and velocity; tau the motor's
  bool enabled = false;
  MitCommand command{};      // the last impedance command received
  bool has_command = false;
  // faults
  Fault fault = Fault::kNone;
  int64_t late_us = 0;      // for kLateReply
  uint8_t error_code = 0;   // for kErrorCode
  int drop_next = 0;        // transient: the next n frames get no reply (then normal again)
  uint64_t frames_seen = 0;
  can_frame last_frame{};   // the last frame this motor received

  // Handles one frame addressed to this motor; fills `reply` and returns whether to send it
  // (after `delay_us`, for a late reply; the other motors are not held up meanwhile).
  bool handle(const can_frame& f, can_frame& reply, int64_t& delay_us);
  // The impedance law at the current state, in the motor's units, saturated; 0 out of motor
  // mode or before a command.
  double impedance_torque() const;
  double motor_position() const { return offset + direction * gear_ratio * p; }
  double motor_velocity() const { return direction * gear_ratio * v; }
};

// Serves a set of motors on one bus end, on its own thread; or, in cycle, on the host's.
class SimulatedMotorBus {
 public:
  SimulatedMotorBus(int fd, std::vector<SimulatedMotor> motors);
  ~SimulatedMotorBus();
  void start();
  void stop();
  // Handles every frame already queued, on the caller's thread (deterministic tests, and the
  // host's bus cycle in cycle).
  int serve_pending();
  // In cycle: the host's motor group calls serve_pending() between sending its frames and
  // reading the replies (MotorGroup::set_after_send), and this bus's thread only sends the
  // injected late replies when they are due. A motor's microcontroller answers in ~0.1 ms
  // whatever the host does; a thread standing in for it on a loaded machine without a
  // real-time kernel is sometimes not scheduled for milliseconds, and the host then sees
  // missed replies no motor would have caused. Set it before the motors are activated.
  void set_in_cycle(bool on);
  bool in_cycle() const { return in_cycle_.load(); }
  // Whether this bus's thread runs: from start() until stop(), or until the host closes its
  // end of a socket bus (the thread then ends rather than poll a closed socket).
  bool serving() const { return serving_.load(); }
  // Runs f(motors) with the serving paused: the way to inject faults or read the motors'
  // state while the bus is served (by this bus's thread or a host's).
  template <class F>
  auto edit(F&& f) {
    std::lock_guard<std::mutex> lock(mutex_);
    return f(motors_);
  }
  // For external motors: sets positions and velocities (n each) and writes the torques the
  // motors apply at that state. Lock-free against the serving thread (atomics per motor): a
  // physics thread descheduled mid-call must not hold up the motors' replies.
  void exchange(const double* q, const double* dq, double* tau, size_t n);
  // For external motors: each one's impedance law as it stands, seen at the joint, rows of
  // (kp, kd, p_cmd, v_cmd, tau_ff), n rows; zeros out of motor mode. A physics simulation that evaluates the
  // law itself at every step (MuJoCo: an affine actuator) reads it once per many steps.
  void impedance(double* law, size_t n) const;
  // Unguarded: with the thread stopped and no host serving in cycle (tests), else use edit().
  std::vector<SimulatedMotor>& motors() { return motors_; }

 private:
  // Both with mutex_ held.
  void serve_one(const can_frame& f);
  void flush_due();
  CanBus bus_;
  std::vector<std::pair<std::chrono::steady_clock::time_point, can_frame>> pending_;  // late replies
  std::vector<SimulatedMotor> motors_;
  // What an external motor shares with the physics: its state in, its last command out.
  struct Port {
    std::atomic<double> p{0.0}, v{0.0};
    std::atomic<double> kp{0.0}, kd{0.0}, p_cmd{0.0}, v_cmd{0.0}, tau_ff{0.0};  // the motor's
    std::atomic<double> offset{0.0};  // the motor's zero (set-zero moves it)
    std::atomic<bool> active{false};  // in motor mode with a command
  };
  std::unique_ptr<Port[]> ports_;
  std::atomic<bool> running_{false};
  std::atomic<bool> in_cycle_{false};
  std::atomic<bool> serving_{false};
  std::mutex mutex_;  // motors_ and pending_, between the thread, a host in cycle and edit()
  std::condition_variable late_reply_;  // in cycle: a late reply was queued
  std::thread thread_;
};

}  // namespace cartpush::can
