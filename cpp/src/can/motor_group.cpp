#include "cartpush/can/motor_group.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

namespace cartpush::can {

namespace {

std::string fixed(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", x);
  return buf;
}

}  // namespace

std::string GroupConfig::validate() const {
  if (motors.empty()) return "no motors configured";
  std::set<int> ids;
  for (const MotorConfig& m : motors) {
    const std::string who = "motor '" + m.name + "'";
    if (m.id == 0 || m.id > 0x7F) return who + ": id must be in 1..127";
    if (!ids.insert(m.id).second) return who + ": id " + std::to_string(m.id) + " is used twice";
    const std::string r = m.range.invalid();
    if (!r.empty()) return who + ": " + r;
    // The command can never ask for more than the firmware can encode, either way.
    const double t_top = std::min(-m.range.t_min, m.range.t_max), v_top = std::min(-m.range.v_min, m.range.v_max);
    if (!(m.torque_limit > 0.0) || m.torque_limit > t_top) {
      return who + ": torque_limit must be positive and at most the firmware's torque range (" + fixed(t_top) +
             " N m), got " + fixed(m.torque_limit);
    }
    if (!(m.velocity_limit > 0.0) || m.velocity_limit > v_top) {
      return who + ": velocity_limit must be positive and at most the firmware's velocity range (" + fixed(v_top) +
             " rad/s), got " + fixed(m.velocity_limit);
    }
    const Mounting& mo = m.mounting;
    if (mo.direction != 1 && mo.direction != -1) return who + ": direction must be 1 or -1";
    if (!(mo.gear_ratio > 0.0 && mo.gear_ratio <= kMaxGearRatio)) {
      return who + ": gear_ratio must be in (0, " + std::to_string(static_cast<int>(kMaxGearRatio)) + "]";
    }
    if (!std::isfinite(mo.offset)) return who + ": offset must be finite";
    if (!(m.p_min < m.p_max)) return who + ": joint position limits need p_min < p_max";
    // The whole joint range must be expressible in the motor's position range.
    const double a = mo.position_to_motor(m.p_min), b = mo.position_to_motor(m.p_max);
    if (std::min(a, b) < m.range.p_min || std::max(a, b) > m.range.p_max) {
      return who + ": the joint limits [" + fixed(m.p_min) + ", " + fixed(m.p_max) + "] rad are motor positions [" +
             fixed(std::min(a, b)) + ", " + fixed(std::max(a, b)) + "], outside the motor's position range";
    }
    if (m.temperature_offset < -kMaxTemperatureOffset || m.temperature_offset > kMaxTemperatureOffset) {
      return who + ": temperature_offset must be in -" + std::to_string(kMaxTemperatureOffset) + ".." +
             std::to_string(kMaxTemperatureOffset);
    }
  }
  if (master_id > CAN_SFF_MASK) return "master_id must be a standard CAN id (0..2047)";
  if (ids.count(static_cast<int>(master_id))) return "master_id " + std::to_string(master_id) + " is also a motor's id";
  // Bounds a robot can live with: a cycle's wait, a stop, a start-up all stay short.
  const auto in = [](int64_t x, int64_t hi) { return x >= 1 && x <= hi; };
  const auto bound = [](const char* what, int64_t hi) { return std::string(what) + " must be in 1.." + std::to_string(hi); };
  if (!in(reply_timeout_us, kMaxReplyTimeoutUs)) return bound("reply_timeout_us", kMaxReplyTimeoutUs);
  if (!in(max_missed_replies, kMaxMissedReplies)) return bound("max_missed_replies", kMaxMissedReplies);
  if (!in(activation_attempts, kMaxActivationAttempts)) return bound("activation_attempts", kMaxActivationAttempts);
  if (!(watchdog_timeout_s > 0.0 && watchdog_timeout_s <= 10.0)) return "watchdog_timeout_s must be in (0, 10] s";
  if (!(damping_kd >= 0.0) || !std::isfinite(damping_kd)) return "damping_kd must not be negative";
  if (!(damping_duration_s >= 0.0 && damping_duration_s <= 60.0)) return "damping_duration_s must be in [0, 60] s";
  if (!(max_temperature_c > 0.0 && max_temperature_c <= 200.0)) return "max_temperature_c must be in (0, 200] deg C";
  return "";
}

MotorGroup::MotorGroup(CanBus& bus, GroupConfig config) : bus_(bus), config_(std::move(config)) {
  const std::string problem = config_.validate();
  if (!problem.empty()) throw std::invalid_argument(problem);
  states_.resize(config_.motors.size());
  commands_.resize(config_.motors.size());
  frames_.resize(config_.motors.size());
  got_.resize(config_.motors.size());
  sent_.resize(config_.motors.size());
  rx_.resize(std::min<size_t>(2 * config_.motors.size() + 8, CanBus::kMaxBatch));
  bus_.set_receive_filter(config_.master_id, CAN_SFF_MASK);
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
  if (after_send_) after_send_();
  bus_.drain();
  lifecycle_ = errors_ >= 2 ? Lifecycle::kFinalized : Lifecycle::kError;
}

int MotorGroup::reply_of(const can_frame& f) const {
  if ((f.can_id & CAN_SFF_MASK) != config_.master_id || (f.can_id & (CAN_EFF_FLAG | CAN_RTR_FLAG | CAN_ERR_FLAG))) {
    return -1;
  }
  if (f.len < 1) return -1;
  for (size_t i = 0; i < config_.motors.size(); ++i)
    if (f.data[0] == config_.motors[i].id) return static_cast<int>(i);
  return -1;
}

void MotorGroup::drop_late_replies(CycleReport& report) {
  // Whatever is queued before this cycle's frames go out answered an earlier cycle.
  int n;
  while ((n = bus_.receive_many(rx_.data(), static_cast<int>(rx_.size()), 0)) > 0) {
    for (int k = 0; k < n; ++k) {
      const int i = reply_of(rx_[k]);
      if (i < 0) continue;
      ++report.late;
      ++states_[i].late;
    }
  }
}

void MotorGroup::take_reply(size_t i, const MitReply& reply, double now_s) {
  const MotorConfig& m = config_.motors[i];
  MotorState& s = states_[i];
  s.motor_p = reply.p;
  if (std::abs(reply.v) > 1.5 * m.velocity_limit && !s.fault) s.fault = kFaultOverspeed;  // the motor's own speed
  double p = reply.p, v = reply.v, tau = reply.tau;
  m.mounting.to_joint(p, v, tau);
  s.p = p, s.v = v, s.tau = tau;
  if (reply.length == 8) {
    s.temperature_c = reply.temperature_c + m.temperature_offset;
    if (s.temperature_c > config_.max_temperature_c && !s.fault) s.fault = kFaultOverTemperature;
  }
  s.consecutive_missed = 0;
  ++s.replies;
  s.last_reply_s = now_s;
  if (reply.error && !s.fault) s.fault = reply.error;
}

bool MotorGroup::exchange(std::vector<can_frame>& frames, double now_s, CycleReport& report, bool count_misses) {
  drop_late_replies(report);
  std::fill(got_.begin(), got_.end(), 0);
  const int expected = bus_.send_many(frames.data(), static_cast<int>(frames.size()), sent_.data());
  report.sent += expected;
  for (size_t i = 0; i < frames.size(); ++i) {
    if (!sent_[i]) {
      got_[i] = 3;  // never sent: no reply will come, and none is waited for
      ++report.send_failed;
      ++send_failures_;
    }
  }
  using clock = std::chrono::steady_clock;
  const auto timeout = std::chrono::microseconds(config_.reply_timeout_us);
  const auto t_end = clock::now() + timeout;  // the replies are due from the send on
  if (after_send_) after_send_();
  while (report.received < expected) {
    // Past the deadline, what is already queued is still read (a zero timeout): a reply the
    // kernel holds arrived while this thread was not running, and a descheduled host thread
    // is not a silent motor. Only an empty queue after the deadline makes a missed reply.
    const auto left = std::chrono::duration_cast<std::chrono::microseconds>(t_end - clock::now());
    const int n = bus_.receive_many(rx_.data(), static_cast<int>(rx_.size()), std::max<int64_t>(left.count(), 0));
    if (n <= 0) {
      if (left.count() <= 0) break;  // nothing more in time
      continue;                      // only other traffic (or an error): wait on
    }
    for (int k = 0; k < n; ++k) {
      const can_frame& f = rx_[k];
      const int i = reply_of(f);
      if (i < 0) {
        ++report.unexpected;  // not a reply of one of our motors
        continue;
      }
      MitReply reply;
      if (decode_reply(f, config_.motors[i].range, reply) != DecodeStatus::kOk) {
        ++report.corrupt;
        continue;
      }
      if (got_[i]) continue;
      got_[i] = 1;
      ++report.received;
      take_reply(static_cast<size_t>(i), reply, now_s);
    }
  }
  if (report.received < expected) {
    // A missed reply may still be on its way: listen one more timeout and drop it, so that
    // it is not read as the next cycle's state.
    int pending = expected - report.received;
    const auto late_end = clock::now() + timeout;
    while (pending > 0) {
      const auto left = std::chrono::duration_cast<std::chrono::microseconds>(late_end - clock::now());
      if (left.count() <= 0) break;
      const int n = bus_.receive_many(rx_.data(), static_cast<int>(rx_.size()), left.count());
      if (n == 0) break;
      for (int k = 0; k < n; ++k) {
        const int i = reply_of(rx_[k]);
        if (i < 0 || got_[i] != 0) continue;
        got_[i] = 2;  // seen late: still a missed reply
        --pending;
        ++report.late;
        ++states_[i].late;
      }
    }
  }
  std::string fault;
  for (size_t i = 0; i < frames.size(); ++i) {
    MotorState& s = states_[i];
    if (got_[i] != 1) {
      ++report.missed;
      ++s.missed;
      if (count_misses && ++s.consecutive_missed >= config_.max_missed_replies && !s.fault) s.fault = kFaultReplyTimeout;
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

bool MotorGroup::collect(Special which, double now_s, std::string& silent) {
  for (size_t i = 0; i < config_.motors.size(); ++i) encode_special(config_.motors[i].id, which, frames_[i]);
  // A loaded host can miss a reply: the frame is repeated (both are idempotent) until every
  // motor has answered once, a bounded number of times.
  std::vector<char> answered(config_.motors.size(), 0);
  size_t n_answered = 0;
  for (int attempt = 0; attempt < config_.activation_attempts && n_answered < answered.size(); ++attempt) {
    CycleReport report;
    if (!exchange(frames_, now_s, report, false)) return false;
    for (size_t i = 0; i < answered.size(); ++i) {
      if (got_[i] == 1 && !answered[i]) answered[i] = 1, ++n_answered;
    }
  }
  silent.clear();
  for (size_t i = 0; i < answered.size(); ++i)
    if (!answered[i]) silent += (silent.empty() ? "'" : ", '") + config_.motors[i].name + "'";
  return true;
}

bool MotorGroup::probe(double now_s) {
  if (lifecycle_ != Lifecycle::kInactive) return false;
  std::string silent;
  if (!collect(Special::kExitMotorMode, now_s, silent)) return false;
  if (!silent.empty()) last_error_ = "no reply to exit-motor-mode in " + std::to_string(config_.activation_attempts) +
                                     " attempts: " + silent;
  return silent.empty();
}

bool MotorGroup::activate(double now_s) {
  if (lifecycle_ != Lifecycle::kInactive) return false;
  std::string silent;
  // First every joint's position, out of motor mode: the firmware answers every frame
  // addressed to it, an exit-motor-mode too, with its state. None enters motor mode unless
  // all are within their limits (a wrong offset or a motor on the wrong id would otherwise be
  // driven towards a limit at once).
  if (!collect(Special::kExitMotorMode, now_s, silent)) return false;
  const char* phase = "exit-motor-mode (the joints read before motor mode)";
  if (silent.empty()) {
    for (size_t i = 0; i < config_.motors.size(); ++i) {
      const MotorConfig& m = config_.motors[i];
      const double q = states_[i].p;
      if (q < m.p_min - kStartLimitTolerance || q > m.p_max + kStartLimitTolerance) {
        states_[i].fault = kFaultOutOfLimits;
        fail("joint '" + m.name + "' reads " + fixed(q) + " rad, outside its limits [" + fixed(m.p_min) + ", " +
             fixed(m.p_max) + "]: a wrong offset or direction, or a motor on the wrong id; not entering motor mode");
        return false;
      }
    }
    lifecycle_ = Lifecycle::kActive;  // exchange() may move it to error
    if (!collect(Special::kEnterMotorMode, now_s, silent)) return false;
    phase = "enter-motor-mode";
  }
  if (!silent.empty()) {
    fail(std::string("not every motor answered ") + phase + " in " + std::to_string(config_.activation_attempts) +
         " attempts: " + silent);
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
  // Positions against the joint's limits; speed, torque and gains against the motor's.
  MitCommand joint = c;
  joint.p = clip(c.p, m.p_min, m.p_max, kSatP);
  MitCommand out = m.mounting.to_motor(joint);
  out.v = clip(out.v, -m.velocity_limit, m.velocity_limit, kSatV);
  out.kp = clip(out.kp, m.range.kp_min, m.range.kp_max, kSatKp);
  out.kd = clip(out.kd, m.range.kd_min, m.range.kd_max, kSatKd);
  out.tau = clip(out.tau, -m.torque_limit, m.torque_limit, kSatTau);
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
