#include "cartpush/can/motor_group.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <set>
#include <stdexcept>

namespace cartpush::can {

std::string GroupConfig::validate() const {
  if (motors.empty()) return "no motors configured";
  std::set<int> ids;
  for (const MotorConfig& m : motors) {
    const std::string who = "motor '" + m.name + "'";
    if (m.id == 0 || m.id > 0x7F) return who + ": id must be in 1..127";
    if (!ids.insert(m.id).second) return who + ": id " + std::to_string(m.id) + " is used twice";
    const std::string r = m.range.invalid();
    if (!r.empty()) return who + ": " + r;
    if (!(m.torque_limit > 0.0) || m.torque_limit > std::min(-m.range.t_min, m.range.t_max)) {
      return who + ": torque_limit must be positive and within the motor's torque range";
    }
    if (!(m.velocity_limit > 0.0) || m.velocity_limit > std::min(-m.range.v_min, m.range.v_max)) {
      return who + ": velocity_limit must be positive and within the motor's velocity range";
    }
    if (!(m.p_min < m.p_max) || m.p_min < m.range.p_min || m.p_max > m.range.p_max) {
      return who + ": position limits need p_min < p_max within the motor's position range";
    }
  }
  if (!(reply_timeout_us > 0)) return "reply_timeout_us must be positive";
  if (!(max_missed_replies >= 1)) return "max_missed_replies must be at least 1";
  if (!(watchdog_timeout_s > 0.0) || !std::isfinite(watchdog_timeout_s)) return "watchdog_timeout_s must be positive";
  if (!(damping_kd >= 0.0) || !std::isfinite(damping_kd)) return "damping_kd must not be negative";
  if (!(damping_duration_s >= 0.0) || !std::isfinite(damping_duration_s)) return "damping_duration_s must not be negative";
  return "";
}

MotorGroup::MotorGroup(CanBus& bus, GroupConfig config) : bus_(bus), config_(std::move(config)) {
  const std::string problem = config_.validate();
  if (!problem.empty()) throw std::invalid_argument(problem);
  states_.resize(config_.motors.size());
  commands_.resize(config_.motors.size());
  frames_.resize(config_.motors.size());
  got_.resize(config_.motors.size());
}

bool MotorGroup::configure() {
  if (lifecycle_ != Lifecycle::kUnconfigured) return false;
  lifecycle_ = Lifecycle::kInactive;
  return true;
}

void MotorGroup::fail(const std::string& why) {
  last_error_ = why;
  ++errors_;
  // Limp motors: exit motor mode (best effort; the bus may be what failed).
  can_frame f;
  for (const MotorConfig& m : config_.motors) {
    encode_special(m.id, Special::kExitMotorMode, f);
    bus_.send(f);
  }
  bus_.drain();
  lifecycle_ = errors_ >= 2 ? Lifecycle::kFinalized : Lifecycle::kError;
}

bool MotorGroup::exchange(std::vector<can_frame>& frames, double now_s, CycleReport& report) {
  bus_.drain();  // late replies of an earlier cycle must not be taken for this one's
  std::fill(got_.begin(), got_.end(), 0);
  auto& got = got_;
  for (const can_frame& f : frames) report.sent += bus_.send(f) ? 1 : 0;
  if (after_send_) after_send_();
  const auto t_end = std::chrono::steady_clock::now() + std::chrono::microseconds(config_.reply_timeout_us);
  while (report.received < static_cast<int>(frames.size())) {
    const auto left = std::chrono::duration_cast<std::chrono::microseconds>(t_end - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    can_frame f;
    const int r = bus_.receive(f, left.count());
    if (r == 0) break;
    if (r < 0) continue;
    MitReply reply;
    size_t i = 0;
    while (i < config_.motors.size() && (f.len < 1 || f.data[0] != config_.motors[i].id)) ++i;
    if (i == config_.motors.size()) {
      ++report.unexpected;  // wrong id: not one of ours
      continue;
    }
    if (decode_reply(f, config_.motors[i].range, reply) != DecodeStatus::kOk) {
      ++report.corrupt;
      continue;
    }
    if (got[i]) continue;
    got[i] = true;
    ++report.received;
    MotorState& s = states_[i];
    s.p = reply.p, s.v = reply.v, s.tau = reply.tau;
    if (reply.extended) s.temperature_c = reply.temperature_c;
    s.consecutive_missed = 0;
    ++s.replies;
    s.last_reply_s = now_s;
    if (reply.error && !s.fault) s.fault = reply.error;
    if (std::abs(reply.v) > 1.5 * config_.motors[i].velocity_limit && !s.fault) s.fault = kFaultOverspeed;
  }
  std::string fault;
  for (size_t i = 0; i < frames.size(); ++i) {
    MotorState& s = states_[i];
    if (!got[i]) {
      ++report.missed;
      ++s.missed;
      if (++s.consecutive_missed >= config_.max_missed_replies && !s.fault) s.fault = kFaultReplyTimeout;
    }
    if (s.fault && fault.empty()) {
      fault = "motor '" + config_.motors[i].name + "' fault code " + std::to_string(s.fault);
    }
  }
  if (!fault.empty()) {
    fail(fault);
    return false;
  }
  return true;
}

bool MotorGroup::activate(double now_s) {
  if (lifecycle_ != Lifecycle::kInactive) return false;
  for (size_t i = 0; i < config_.motors.size(); ++i) encode_special(config_.motors[i].id, Special::kEnterMotorMode, frames_[i]);
  CycleReport report;
  lifecycle_ = Lifecycle::kActive;  // exchange() may move it to error
  if (!exchange(frames_, now_s, report)) return false;
  if (report.received != static_cast<int>(config_.motors.size())) {
    fail("not every motor answered enter-motor-mode");
    return false;
  }
  for (size_t i = 0; i < commands_.size(); ++i) commands_[i] = stop_command(i, StopMode::kDamping);
  command_time_s_ = now_s;
  watchdog_ = false;
  return true;
}

bool MotorGroup::deactivate() {
  if (lifecycle_ != Lifecycle::kActive) return false;
  for (size_t i = 0; i < config_.motors.size(); ++i) encode_special(config_.motors[i].id, Special::kExitMotorMode, frames_[i]);
  CycleReport report;
  exchange(frames_, command_time_s_, report);
  if (lifecycle_ == Lifecycle::kActive) lifecycle_ = Lifecycle::kInactive;
  return lifecycle_ == Lifecycle::kInactive;
}

bool MotorGroup::recover() {
  if (lifecycle_ != Lifecycle::kError) return false;
  for (MotorState& s : states_) s.fault = 0, s.consecutive_missed = 0;
  lifecycle_ = Lifecycle::kInactive;
  return true;
}

bool MotorGroup::set_commands(const std::vector<MitCommand>& commands, double now_s) {
  if (lifecycle_ != Lifecycle::kActive || commands.size() != commands_.size() || !std::isfinite(now_s)) {
    ++refused_;
    return false;
  }
  for (const MitCommand& c : commands) {
    if (!std::isfinite(c.p) || !std::isfinite(c.v) || !std::isfinite(c.kp) || !std::isfinite(c.kd) ||
        !std::isfinite(c.tau)) {
      ++refused_;  // the previous command stays; the watchdog catches a source that keeps failing
      return false;
    }
  }
  commands_ = commands;
  command_time_s_ = now_s;
  return true;
}

MitCommand MotorGroup::limited(size_t i, const MitCommand& c, uint8_t& saturated) const {
  const MotorConfig& m = config_.motors[i];
  auto clip = [&saturated](double x, double lo, double hi, uint8_t bit) {
    if (x < lo || x > hi) saturated |= bit;
    return std::fmin(hi, std::fmax(lo, x));
  };
  MitCommand out;
  out.p = clip(c.p, m.p_min, m.p_max, kSatP);
  out.v = clip(c.v, -m.velocity_limit, m.velocity_limit, kSatV);
  out.kp = clip(c.kp, m.range.kp_min, m.range.kp_max, kSatKp);
  out.kd = clip(c.kd, m.range.kd_min, m.range.kd_max, kSatKd);
  out.tau = clip(c.tau, -m.torque_limit, m.torque_limit, kSatTau);
  return out;
}

MitCommand MotorGroup::stop_command(size_t i, StopMode mode) const {
  MitCommand c;  // zero torque: kp = kd = tau = 0
  c.p = std::fmin(config_.motors[i].p_max, std::fmax(config_.motors[i].p_min, states_[i].p));
  if (mode == StopMode::kDamping) c.kd = config_.damping_kd;  // v = 0: damping only, bounded by kd
  return c;
}

void MotorGroup::estop(double now_s) {
  if (!estop_) stop_since_s_ = watchdog_ ? stop_since_s_ : now_s;
  estop_ = true;
}

void MotorGroup::reset_estop() { estop_ = false; }

void MotorGroup::reset_watchdog() {
  watchdog_ = false;
  command_time_s_ = -1.0;  // a fresh command is needed before motion resumes
}

CycleReport MotorGroup::cycle(double now_s) {
  CycleReport report;
  if (lifecycle_ != Lifecycle::kActive) return report;
  if (!watchdog_ && (command_time_s_ < 0.0 || now_s - command_time_s_ > config_.watchdog_timeout_s)) {
    watchdog_ = true;
    if (!estop_) stop_since_s_ = now_s;
  }
  report.watchdog = watchdog_;
  report.estop = estop_;
  if (watchdog_ || estop_) {
    report.stop = (now_s - stop_since_s_) < config_.damping_duration_s ? StopMode::kDamping : StopMode::kZeroTorque;
  }
  for (size_t i = 0; i < commands_.size(); ++i) {
    const MitCommand c = report.stop == StopMode::kNone ? commands_[i] : stop_command(i, report.stop);
    const MitCommand safe = limited(i, c, report.saturated);  // limits last
    encode_command(config_.motors[i].id, safe, config_.motors[i].range, frames_[i]);
  }
  exchange(frames_, now_s, report);
  return report;
}

}  // namespace cartpush::can
