#include "cartpush/can/sim_motor.hpp"

#include <pthread.h>
#include <sched.h>

#include <algorithm>
#include <chrono>
#include <cmath>

namespace cartpush::can {

bool SimulatedMotor::handle(const can_frame& f, can_frame& reply, int64_t& delay_us) {
  ++frames_seen;
  last_frame = f;
  delay_us = 0;
  Special which;
  if (is_special(f, which)) {
    if (which == Special::kEnterMotorMode) enabled = true;
    if (which == Special::kExitMotorMode) enabled = false, tau = 0.0, has_command = false;
    if (which == Special::kSetZero) offset = -direction * gear_ratio * p;  // the reading is 0 here from now on
  } else {
    MitCommand c;
    if (decode_command(f, range, c) != DecodeStatus::kOk) return false;
    command = c;
    has_command = true;
    tau = impedance_torque();
    if (!external) {
      // semi-implicit Euler on the joint's inertia; hard stops absorb the motion
      const double joint_tau = direction * gear_ratio * tau;
      v += step_s * (joint_tau - damping * v) / inertia;
      p += step_s * v;
      if (p < p_min || p > p_max) {
        p = std::fmin(p_max, std::fmax(p_min, p));
        v = 0.0;
      }
    }
  }
  if (fault == Fault::kNoReply) return false;
  if (drop_next > 0) {
    --drop_next;
    return false;
  }
  MitReply r;
  r.id = fault == Fault::kWrongId ? static_cast<uint8_t>(id + 100) : id;
  r.p = motor_position(), r.v = motor_velocity(), r.tau = tau;
  r.temperature_c = static_cast<int>(std::lround(temperature_c)) - temperature_offset;
  r.voltage_code = 200;
  r.error = fault == Fault::kErrorCode ? error_code : 0;
  encode_reply(r, range, reply_length, master_id, reply);
  if (fault == Fault::kCorruptFrame) reply.len = 3;
  if (fault == Fault::kLateReply) delay_us = late_us;
  return true;
}

double SimulatedMotor::impedance_torque() const {
  if (!enabled || !has_command) return 0.0;
  const double t = command.kp * (command.p - motor_position()) + command.kd * (command.v - motor_velocity()) + command.tau;
  return std::fmin(torque_limit, std::fmax(-torque_limit, t));
}

void SimulatedMotorBus::exchange(const double* q, const double* dq, double* tau, size_t n) {
  for (size_t i = 0; i < n && i < motors_.size(); ++i) {
    Port& port = ports_[i];
    port.p.store(q[i], std::memory_order_relaxed);
    port.v.store(dq[i], std::memory_order_relaxed);
    const SimulatedMotor& m = motors_[i];  // its mounting and limit: fixed after construction
    const double s = m.direction * m.gear_ratio;
    double t = 0.0;
    if (port.active.load(std::memory_order_acquire)) {
      const double pm = port.offset.load(std::memory_order_relaxed) + s * q[i], vm = s * dq[i];
      t = port.kp.load(std::memory_order_relaxed) * (port.p_cmd.load(std::memory_order_relaxed) - pm) +
          port.kd.load(std::memory_order_relaxed) * (port.v_cmd.load(std::memory_order_relaxed) - vm) +
          port.tau_ff.load(std::memory_order_relaxed);
      t = std::fmin(m.torque_limit, std::fmax(-m.torque_limit, t));
    }
    tau[i] = s * t;  // at the joint
  }
}

void SimulatedMotorBus::impedance(double* law, size_t n) const {
  for (size_t i = 0; i < n && i < motors_.size(); ++i) {
    const Port& port = ports_[i];
    double* row = law + 5 * i;
    if (!port.active.load(std::memory_order_acquire)) {
      std::fill(row, row + 5, 0.0);
      continue;
    }
    // s tau_m = s kp (p_cmd - off - s q) + ... = s^2 kp ((p_cmd - off) / s - q) + s^2 kd (v_cmd / s - dq) + s tau_ff
    const double s = motors_[i].direction * motors_[i].gear_ratio;
    row[0] = s * s * port.kp.load(std::memory_order_relaxed), row[1] = s * s * port.kd.load(std::memory_order_relaxed);
    row[2] = (port.p_cmd.load(std::memory_order_relaxed) - port.offset.load(std::memory_order_relaxed)) / s;
    row[3] = port.v_cmd.load(std::memory_order_relaxed) / s;
    row[4] = s * port.tau_ff.load(std::memory_order_relaxed);
  }
}

SimulatedMotorBus::SimulatedMotorBus(int fd, std::vector<SimulatedMotor> motors)
    : bus_(fd, true), motors_(std::move(motors)), ports_(new Port[motors_.size()]) {
  // An external motor answers with its port's state: the joints it was built at until the
  // physics first sets them (a host may ask before then).
  for (size_t i = 0; i < motors_.size(); ++i) {
    ports_[i].offset.store(motors_[i].offset);
    ports_[i].p.store(motors_[i].p), ports_[i].v.store(motors_[i].v);
  }
}

SimulatedMotorBus::~SimulatedMotorBus() { stop(); }

void SimulatedMotorBus::serve_one(const can_frame& f) {
  for (size_t i = 0; i < motors_.size(); ++i) {
    SimulatedMotor& m = motors_[i];
    if (f.can_id == m.id) {
      can_frame reply;
      int64_t delay_us = 0;
      Port& port = ports_[i];
      if (m.external) m.p = port.p.load(std::memory_order_relaxed), m.v = port.v.load(std::memory_order_relaxed);
      const bool answered = m.handle(f, reply, delay_us);
      if (m.external) {
        port.active.store(false, std::memory_order_release);
        port.kp.store(m.command.kp, std::memory_order_relaxed), port.kd.store(m.command.kd, std::memory_order_relaxed);
        port.p_cmd.store(m.command.p, std::memory_order_relaxed), port.v_cmd.store(m.command.v, std::memory_order_relaxed);
        port.tau_ff.store(m.command.tau, std::memory_order_relaxed);
        port.offset.store(m.offset, std::memory_order_relaxed);
        port.active.store(m.enabled && m.has_command, std::memory_order_release);
      }
      if (!answered) return;
      if (delay_us > 0) {
        pending_.emplace_back(std::chrono::steady_clock::now() + std::chrono::microseconds(delay_us), reply);
      } else {
        bus_.send(reply);
      }
      return;
    }
  }
}

void SimulatedMotorBus::flush_due() {
  const auto now = std::chrono::steady_clock::now();
  for (size_t i = 0; i < pending_.size();) {
    if (pending_[i].first <= now) {
      bus_.send(pending_[i].second);
      pending_.erase(pending_.begin() + static_cast<long>(i));
    } else {
      ++i;
    }
  }
}

void SimulatedMotorBus::start() {
  if (running_.exchange(true)) return;
  serving_ = true;
  thread_ = std::thread([this] {
    can_frame f;
    while (running_.load(std::memory_order_relaxed)) {
      if (in_cycle_.load(std::memory_order_relaxed)) {  // the host serves: only the late replies
        std::unique_lock<std::mutex> lock(mutex_);
        auto wake = std::chrono::steady_clock::now() + std::chrono::milliseconds(2);
        for (const auto& p : pending_) wake = std::min(wake, p.first);
        late_reply_.wait_until(lock, wake);
        flush_due();
        continue;
      }
      bool waiting;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        waiting = !pending_.empty();
      }
      const bool got = bus_.receive(f, waiting ? 200 : 2000) == 1;
      // The host is gone: without this the thread would spin on the closed end (poll
      // returns at once), at the real-time priority above the host's loops.
      if (!got && bus_.peer_closed()) break;
      std::lock_guard<std::mutex> lock(mutex_);
      if (got) serve_one(f);
      flush_due();
    }
    serving_ = false;
  });
  // The simulated motors stand for microcontrollers of their own, which answer whatever the
  // host is doing: where allowed (root or CAP_SYS_NICE) their thread preempts the host's
  // threads, the runtime's real-time ones included. It sleeps between frames, so it never
  // starves them. Else: as it is.
  sched_param param{};
  param.sched_priority = 60;
  pthread_setschedparam(thread_.native_handle(), SCHED_FIFO, &param);
}

void SimulatedMotorBus::set_in_cycle(bool on) {
  in_cycle_.store(on);
  late_reply_.notify_all();
}

void SimulatedMotorBus::stop() {
  if (running_.exchange(false) && thread_.joinable()) {
    late_reply_.notify_all();
    thread_.join();
  }
}

int SimulatedMotorBus::serve_pending() {
  std::lock_guard<std::mutex> lock(mutex_);
  can_frame f;
  int n = 0;
  while (bus_.receive(f, 0) == 1) {
    serve_one(f);
    ++n;
  }
  flush_due();
  if (!pending_.empty()) late_reply_.notify_one();
  return n;
}

}  // namespace cartpush::can
