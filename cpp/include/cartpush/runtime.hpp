// The on-robot runtime: the arm controller at its rate (3 kHz default) on one thread, the
// motor bus at the CAN rate (500 Hz default) on another (a bus exchange waits for replies and
// must not delay the control loop), plans from the planner in Python at its own rate, and
// the base commanded by velocity through a small driver interface. They meet in two small
// mutex-guarded buffers: the motors' latest state and the latest torque command. A plan older
// than the plan timeout is a safe stop: the base stops and the arms hold where they are. A
// motor-group fault, e-stop or watchdog stops the base in the same bus cycle, latched.
// Deadline misses of both loops are counted.
#pragma once

#include <atomic>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include <Eigen/Core>

#include "cartpush/can/motor_group.hpp"
#include "cartpush/controllers.hpp"
#include "cartpush/dual_arm.hpp"
#include "cartpush/pi_mutex.hpp"

namespace cartpush {

class BaseDriver {
 public:
  virtual ~BaseDriver() = default;
  virtual void command(double v, double w, double now_s) = 0;
};

// A unicycle that integrates the last command: the base of the simulation and the tests.
class SimulatedBase final : public BaseDriver {
 public:
  void command(double v, double w, double now_s) override;
  Eigen::Vector3d pose() const;
  Eigen::Vector2d last_command() const;

 private:
  mutable PiMutex mutex_;
  Eigen::Vector3d pose_ = Eigen::Vector3d::Zero();
  Eigen::Vector2d cmd_ = Eigen::Vector2d::Zero();
  double t_ = -1.0;
};

struct Plan {
  Eigen::Vector3d z = Eigen::Vector3d(0.0, 0.0, 0.45);  // arm reference (theta1, theta2, R)
  double grasp_width = 0.4;
  double v0 = 0.0, w0 = 0.0;  // base command
  double stamp_s = -1.0;      // runtime clock; < 0: never set
};

struct RuntimeConfig {
  double control_hz = 3000.0;
  double can_hz = 500.0;
  double plan_timeout_s = 0.3;
  // SCHED_FIFO priority of both loops' threads (1..99), where the process may (root,
  // CAP_SYS_NICE, or an rtprio limit); else, and with 0, the normal scheduler. Without it a
  // busy machine can hold the control loop off for milliseconds while the bus goes on.
  int thread_priority = 0;
  std::string validate() const;
};

struct RuntimeStats {
  uint64_t control_ticks = 0, can_cycles = 0;
  uint64_t control_misses = 0, can_misses = 0;  // a period that ended after its deadline
  double max_lateness_us = 0.0;                 // worst wake-up lateness of the control loop
  double max_can_lateness_us = 0.0;             // and of the bus loop
  uint64_t stale_plan_stops = 0;                // transitions into the safe stop
  bool stopped_for_stale_plan = false;
  uint64_t missed_replies = 0;
  double elapsed_s = 0.0;
  bool realtime = false;  // both loops ran under SCHED_FIFO at thread_priority
  // The motor group left `active` (a latched fault) or stopped the motors (e-stop, watchdog):
  // the base was commanded to zero in the same bus cycle and is held there for good.
  bool stopped_for_fault = false;
  std::string fault;          // the group's last error, or "e-stop" / "command watchdog"
  std::string fault_motor;    // the motor whose fault latched ("" when none is named)
  int fault_code = 0;         // its code (motor-reported 1..127, host 0x81 / 0x82)
  // The bus cycle (index from 0) whose exchange showed the fault, and the one in which the base
  // was commanded to zero for it: the same cycle, unless something is wrong.
  int64_t fault_cycle = -1, base_stop_cycle = -1;
};

class Runtime {
 public:
  Runtime(const DualArmModel& model, can::MotorGroup& group, BaseDriver& base, std::unique_ptr<Controller> controller,
          RuntimeConfig config);
  ~Runtime();

  double now_s() const;  // seconds since construction, monotonic
  void set_plan(Plan plan);  // thread-safe; stamp_s < 0 means "now"
  // Runs the loops for `seconds` and returns (the binding releases the GIL).
  RuntimeStats run_for(double seconds);
  // The same loops on the caller's thread in lockstep on a simulated clock: each bus period
  // one bus cycle, then control_hz / can_hz controller ticks. The clock starts at the first
  // call and goes on from call to call (so does the controller). Deterministic where the
  // motors answer within the cycle (simulated motors served in it): for tests and replays,
  // never on a robot (no deadline is kept). Not to be mixed with start() or run_for().
  RuntimeStats run_lockstep(double seconds);
  void start();  // the loops on threads of their own, until stop()
  void stop();
  // Thread-safe e-stop: the bus thread stops the motors (latched in the group) and the base.
  void estop() { estop_request_.store(true); }
  RuntimeStats stats() const;
  // The arm joints as the motors last reported them (the bus thread's latest replies).
  void joint_state(Vector6d& q, Vector6d& dq) const;
  // The controller at its last tick: z_d - z (the tracking error in local coordinates) and
  // its disturbance estimate (zeros for controllers without an observer).
  void controller_state(Eigen::Vector3d& error, Eigen::Vector3d& disturbance) const;

 private:
  struct ControlTickState {
    Measurement m;
    Reference ref;
    bool held = false;
    Eigen::Vector3d hold_z = Eigen::Vector3d::Zero();
  };
  // One period of each loop at time t, shared by the threaded loops and the lockstep.
  void control_start(ControlTickState& st);
  void control_tick(double t, double dt, ControlTickState& st);
  void can_tick(double t);
  void load_joint_state();  // the io buffers from the group's last replies
  struct Lockstep {
    double t0 = 0.0;
    int64_t cycles = 0;
    ControlTickState control;
  };
  std::unique_ptr<Lockstep> lockstep_;  // run_lockstep's clock and controller, from its first call
  void control_loop(double until_s);
  void can_loop(double until_s);
  void launch(double until_s);  // both loops' threads
  // Called first on each loop's thread: real-time scheduling where configured and allowed.
  void enter_realtime();

  const DualArmModel& model_;
  can::MotorGroup& group_;
  BaseDriver& base_;
  std::unique_ptr<Controller> controller_;
  RuntimeConfig config_;
  std::chrono::steady_clock::time_point t0_;
  // Shared with the planner's (ordinary) threads: priority inheritance (pi_mutex.hpp).
  mutable PiMutex plan_mutex_, stats_mutex_, io_mutex_;
  Plan plan_;
  Vector6d q_ = Vector6d::Zero(), dq_ = Vector6d::Zero(), tau_ = Vector6d::Zero();  // io buffers
  Vector6d sent_tau_ = Vector6d::Zero();  // the torque the motors hold: the last one sent
  std::vector<can::MitCommand> commands_ = std::vector<can::MitCommand>(6);  // bus thread only
  Eigen::Vector3d error_ = Eigen::Vector3d::Zero(), disturbance_ = Eigen::Vector3d::Zero();  // io_mutex_
  bool held_ = false;
  bool base_stopped_ = false;  // bus thread only
  RuntimeStats stats_;
  std::atomic<bool> running_{false};
  std::atomic<bool> estop_request_{false};
  std::atomic<int> realtime_threads_{0};
  std::thread thread_, can_thread_;
};

}  // namespace cartpush
