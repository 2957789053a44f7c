// The six arm motors on one bus: one command per motor per cycle, replies matched by id,
// per-motor state, and the safety a real robot needs:
//   - lifecycle: unconfigured -> configure() -> inactive -> activate() -> active ->
//     deactivate() -> inactive; commands are refused unless active; an error (a motor fault,
//     replies lost) puts the group in `error` (motors sent to exit motor mode: the SCARA arms
//     move in the horizontal plane, so zero torque is safe); recover() returns to inactive,
//     and a second error finalizes the group for good.
//   - command watchdog: no fresh command within the timeout -> bounded damping (kd only) for
//     a while, then zero torque; latched until reset_watchdog().
//   - e-stop: the same stop sequence, latched until reset_estop().
//   - limits applied last, after the finiteness check: torque, velocity, position, gains.
//   - faults latched per motor with a code (the motor's own, or the host's: timeout, overspeed,
//     over-temperature, a joint outside its limits at activation).
//   - joint units at this class's interface: each motor's Mounting (direction, reduction,
//     offset) is applied here, to every command sent and every reply read; the limits below
//     are the joint's (positions, from the URDF) and the motor's (torque, velocity: its firmware).
//   - activation reads every joint first, out of motor mode (the replies to exit-motor-mode),
//     and refuses to enter motor mode when one is outside its limits: a wrong offset or a
//     motor on the wrong id would otherwise be driven to a limit at once.
//   - a frame the bus would not take (ENOBUFS on a full interface queue, a full socket) is
//     counted and not waited for: its motor's reply is missed at once, towards the fault.
//   - replies accepted only from the master id (a receive filter on the bus) with the motor's
//     id in byte 0, within the cycle's reply timeout. A reply after the timeout is a missed
//     reply: after a miss the group listens one more timeout for the late frame and drops it
//     (and drops late frames found queued at the next cycle's start), so a motor that is
//     always late latches after max_missed_replies cycles instead of being read one cycle
//     stale. (The protocol has no sequence numbers: a reply later than two timeouts cannot
//     be told from the next cycle's.)
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "cartpush/can/can_bus.hpp"
#include "cartpush/can/mit_protocol.hpp"
#include "cartpush/can/mounting.hpp"

namespace cartpush::can {

// Host-side fault codes (motor-reported codes are 1..0x7F).
constexpr uint8_t kFaultReplyTimeout = 0x81;
constexpr uint8_t kFaultOverspeed = 0x82;
constexpr uint8_t kFaultOverTemperature = 0x83;
constexpr uint8_t kFaultOutOfLimits = 0x84;  // at activation: a joint read outside its limits

struct MotorConfig {
  std::string name;
  uint8_t id = 1;
  MotorRange range;
  double torque_limit = 18.0;    // N m at the motor, <= the range's t_max
  double velocity_limit = 8.0;   // rad/s at the motor: commands clipped to it, measured beyond 1.5x is a fault
  double p_min = -2.6, p_max = 2.6;  // rad, the joint's: command positions clipped to them
  Mounting mounting;
  // The reply's temperature byte is raw + temperature_offset deg C: firmware differ (0, -40).
  int temperature_offset = 0;
};

// Bounds of the integer settings (GroupConfig::validate and the bindings' parser share them).
constexpr int64_t kMaxReplyTimeoutUs = 1000000;
constexpr int kMaxMissedReplies = 1000;
constexpr int kMaxActivationAttempts = 100;
constexpr double kMaxGearRatio = 1000.0;
constexpr int kMaxTemperatureOffset = 100;
// How far past its limit a joint may read at activation (rad): a joint resting on its hard
// stop reads a little beyond the URDF's limit; a wrong offset or id is far beyond it.
constexpr double kStartLimitTolerance = 0.05;

struct GroupConfig {
  std::vector<MotorConfig> motors;
  uint32_t master_id = 0;            // the host's id: where the motors send their replies
  int64_t reply_timeout_us = 1500;   // per cycle, for all replies
  int activation_attempts = 3;       // enter-motor-mode sent up to this often before giving up
  int max_missed_replies = 3;        // consecutive, per motor, before it is a fault
  double watchdog_timeout_s = 0.05;  // a command older than this trips the watchdog
  double damping_kd = 0.8;           // N m s / rad during the stop
  double damping_duration_s = 0.5;   // then zero torque
  double max_temperature_c = 80.0;   // a reply hotter than this latches kFaultOverTemperature
  // Empty when valid, else the first problem, naming the motor or field.
  std::string validate() const;
};

enum class Lifecycle { kUnconfigured, kInactive, kActive, kError, kFinalized };
enum class StopMode { kNone, kDamping, kZeroTorque };

struct MotorState {
  double p = 0.0, v = 0.0, tau = 0.0;  // the joint's (rad, rad/s, N m), through the mounting
  double motor_p = 0.0;                // the motor's own reading (rad): what calibration needs
  int temperature_c = 0;
  uint8_t fault = 0;  // latched, 0 = none
  int consecutive_missed = 0;
  uint64_t replies = 0, missed = 0, late = 0;
  double last_reply_s = -1.0;
};

struct CycleReport {
  int sent = 0, received = 0, missed = 0, late = 0, unexpected = 0, corrupt = 0;
  int send_failed = 0;  // frames the bus did not take (ENOBUFS, a full queue): their replies are missed
  uint8_t saturated = 0;  // OR of the SaturatedField bits of this cycle's commands
  StopMode stop = StopMode::kNone;
  bool watchdog = false, estop = false;
};

class MotorGroup {
 public:
  MotorGroup(CanBus& bus, GroupConfig config);  // throws std::invalid_argument from validate()

  bool configure();
  // Enter motor mode: every joint read first (exit-motor-mode frames, answered with the
  // motor's state) and refused with a kFaultOutOfLimits fault if one is outside its limits.
  bool activate(double now_s);
  // Reads every motor's state without entering motor mode (exit-motor-mode frames, whose
  // replies carry it): for calibration, from inactive only. False if a motor did not answer.
  bool probe(double now_s);
  bool deactivate();
  bool recover();  // from error back to inactive, faults cleared; not from finalized

  // Stores the commands for the next cycles; false (refused, counted) unless active or if
  // any value is non-finite.
  bool set_commands(const std::vector<MitCommand>& commands, double now_s);
  // One bus cycle at time now_s; does nothing unless active.
  CycleReport cycle(double now_s);

  void estop(double now_s);
  void reset_estop();
  void reset_watchdog();

  Lifecycle lifecycle() const { return lifecycle_; }
  const std::vector<MotorState>& states() const { return states_; }
  const GroupConfig& config() const { return config_; }
  int error_count() const { return errors_; }
  uint64_t refused_commands() const { return refused_; }
  uint64_t send_failures() const { return send_failures_; }  // frames the bus did not take
  bool watchdog_tripped() const { return watchdog_; }
  bool estopped() const { return estop_; }
  std::string last_error() const { return last_error_; }
  // Called after every batch of frames sent (a cycle's, or the exit-motor-mode frames of a
  // fault) and before the replies are read: simulated motors served on this thread
  // (SimulatedMotorBus::set_in_cycle) answer there, with no thread hand-off.
  void set_after_send(std::function<void()> hook) { after_send_ = std::move(hook); }

 private:
  void fail(const std::string& why);
  // Sends the special frame `which` to every motor, repeated up to activation_attempts times
  // until each has answered; `silent` lists those that never did. False if exchange() failed.
  bool collect(Special which, double now_s, std::string& silent);
  // Sends `frames` (one per motor, in motor order) and collects the replies. With
  // `count_misses`, missed replies count towards the reply-timeout fault.
  bool exchange(std::vector<can_frame>& frames, double now_s, CycleReport& report, bool count_misses = true);
  // The motor whose reply `f` is (index), or -1.
  int reply_of(const can_frame& f) const;
  void drop_late_replies(CycleReport& report);
  // A motor's reply in time: its state through the mounting, and the faults it shows.
  void take_reply(size_t i, const MitReply& reply, double now_s);
  // A joint command within the limits, in the motor's units (the mounting applied).
  MitCommand limited(size_t i, const MitCommand& c, uint8_t& saturated) const;
  MitCommand stop_command(size_t i, StopMode mode) const;

  CanBus& bus_;
  GroupConfig config_;
  Lifecycle lifecycle_ = Lifecycle::kUnconfigured;
  std::vector<MotorState> states_;
  std::vector<MitCommand> commands_;
  std::vector<can_frame> frames_;
  // per motor this cycle: 0 no reply, 1 a reply in time, 2 one after the timeout (still a miss),
  // 3 its frame was not sent (a miss, not waited for); preallocated: no allocation per cycle
  std::vector<char> got_;
  std::vector<char> sent_;    // per motor this cycle: its frame went out
  std::vector<can_frame> rx_;  // the frames one receive_many takes
  double command_time_s_ = -1.0;
  bool watchdog_ = false, estop_ = false;
  double stop_since_s_ = 0.0;
  int errors_ = 0;
  uint64_t refused_ = 0, send_failures_ = 0;
  std::string last_error_;
  std::function<void()> after_send_;
};

}  // namespace cartpush::can
