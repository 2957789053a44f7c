// The arm controllers of the paper's adaptive-control experiments, behind one interface.
//
//   ours (GOB)  TD -> Geometric Observer on theta1, theta2 + LESO on R -> nonlinear
//               feedback (fal) -> tau_theta = b^-1 (u_z - xi_hat) -> force projection + low-gain joint PD
//   ours (LESO) the same with the linear ESO on every channel
//   PD          joint PD to q_d = Psi_s^-1(psi_d)                     (K_p = 15, K_d = sqrt(30))
//   PD+L        joint PD (K_p = 5) + local-coordinate PD (K_P = 20, K_D = 2 sqrt(10)) on
//               Kalman-filtered z' through force projection
//   DPD         dual loop: joint PD (inner) to a target that an outer local-coordinate
//               loop moves by the integrated error (bounded)
//   MRAC        reference model (a_m, b_m), Lyapunov adaptation of K_z, K_r (and a bias),
//               low-pass on z_d, through force projection + low-gain joint PD
//
// Every controller has a fixed parameter set validated at construction beside a
// preallocated state; step() never allocates. A non-finite measurement or reference
// leaves the last safe command in place and is counted; the torque saturation to the
// motors' limits is the last stage, after the finiteness check.
#pragma once

#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "cartpush/adrc.hpp"
#include "cartpush/dual_arm.hpp"
#include "cartpush/local_state.hpp"

namespace cartpush {

struct Measurement {
  Vector6d q = Vector6d::Zero();   // joint angles
  Vector6d dq = Vector6d::Zero();  // joint rates
};

// The last command as an MIT impedance command per joint: the motor applies
// kp (q_d - q) + kd (dq_d - dq) + tau_ff itself, at its own (fast) rate, so the joint PD
// part runs in the motor and only tau_ff has to cross the slow CAN bus.
struct Impedance {
  Vector6d q_d = Vector6d::Zero(), dq_d = Vector6d::Zero(), tau_ff = Vector6d::Zero();
  double kp = 0.0, kd = 0.0;
};

struct Reference {
  Eigen::Vector3d z = Eigen::Vector3d::Zero();  // desired (theta1, theta2, R)
  double grasp_width = 0.4;                     // L, held by the joint PD
};

// Named scalar parameters, read and written by name at configuration time.
using ParameterList = std::vector<std::pair<std::string, double>>;
// Where a tuner may search a parameter: [lo, hi] (hi > lo), or nowhere (the default).
struct ParameterRange {
  double lo = 0.0, hi = 0.0;
};
// A parameter a tuner may search, over [lo, hi] (log-uniform where lo > 0).
struct TunableRange {
  std::string name;
  double lo, hi;
};

class Controller {
 public:
  virtual ~Controller() = default;
  Controller(const Controller&) = delete;
  Controller& operator=(const Controller&) = delete;

  // One control period: returns the saturated joint torque command (6). With
  // observe_command = false the observers wait for observe(), which tells them the torque the
  // motors actually apply over the period: between CAN ticks that is the held impedance
  // command evaluated at the current state, not this new command.
  const Vector6d& step(const Measurement& m, const Reference& ref, double dt, bool observe_command = true);
  // The torque applied over the period just stepped (after step(..., false)); non-finite
  // input is counted and ignored, as is a call after a step that found an invalid state.
  void observe(const Vector6d& applied_torque, double dt);
  // Clears the internal state and aligns it with measurement m; the command becomes zero.
  void reset(const Measurement& m);

  const std::string& name() const { return name_; }
  ParameterList parameters() const;
  // The parameters this controller declares tunable, and the ranges it declares for them:
  // around the defaults, wide enough to matter, narrow enough to stay a controller.
  std::vector<TunableRange> tunable() const;
  const Vector6d& last_command() const { return command_; }
  long nonfinite_count() const { return nonfinite_; }        // rejected non-finite inputs or outputs
  long invalid_state_count() const { return invalid_state_; }  // q outside the joint limits
  long unreachable_reference_count() const { return unreachable_ref_; }
  // Disturbance estimate xi_hat (zero for controllers without an observer).
  virtual Eigen::Vector3d disturbance_estimate() const { return Eigen::Vector3d::Zero(); }
  // The reference the feedback acts on (smoothed for TD / low-pass controllers).
  virtual Eigen::Vector3d shaped_reference() const { return last_ref_.z; }
  const LocalState& local_state() const { return local_; }
  const Impedance& impedance() const { return impedance_; }

 protected:
  Controller(const DualArmModel& model, std::string name);
  // Adds name -> field to the parameter table (called by each constructor); values are
  // validated once, at the end of construction, with validate().
  // What a parameter's value may be: gains and time constants are positive, rates and
  // damping non-negative; only bounds such as xi_min may take any sign.
  enum class Sign { kPositive, kNonNegative, kAny };
  void expose(const char* name, double* field, Sign sign, ParameterRange tune = {});
  void validate() const;
  void set_parameters(const ParameterList& overrides);

  virtual void compute(const Measurement& m, const Reference& ref, double dt, Vector6d& tau) = 0;
  virtual void reset_state(const Measurement& m) = 0;
  // Called with the command actually sent (after saturation, or the held one), for
  // observers that must see the achieved input rather than the requested one.
  virtual void applied(const Vector6d& /*command*/, double /*dt*/) {}

  // Generalized force on z of a joint torque command by virtual work: sum Jv^T J^-T tau.
  Eigen::Vector3d local_force(const Vector6d& tau) const;

  // Joint PD towards q_d = Psi_s^-1(z_d, L); keeps the last reachable target when z_d is
  // not reachable (counted). dz_d maps to dq_d through the Jacobians of the current state.
  Vector6d joint_pd(const Measurement& m, const Eigen::Vector3d& z_d, const Eigen::Vector3d& dz_d, double grasp_width,
                    double kp, double kd);
  Vector6d project(const Eigen::Vector3d& tau_theta) const;

  const DualArmModel& model_;
  DualArmData data_;
  LocalState local_;
  Reference last_ref_;
  double eta_ = 0.5;  // share of the left arm in force projection
  int elbow_left_ = -1, elbow_right_ = 1;

 private:
  struct Entry {
    std::string name;
    double* field;
    Sign sign;
    ParameterRange tune;
  };
  std::string name_;
  std::vector<Entry> table_;
  Vector6d command_ = Vector6d::Zero();
  Vector6d q_target_ = Vector6d::Zero();
  Vector6d pd_torque_ = Vector6d::Zero();
  Impedance impedance_;
  long nonfinite_ = 0, invalid_state_ = 0, unreachable_ref_ = 0;
};

// Makes a controller by name: "gob", "leso", "pd", "pd+l", "dpd", "mrac". Overrides
// replace default parameters by name; an unknown controller or parameter name, or a
// value that fails validation, throws std::invalid_argument naming it.
std::unique_ptr<Controller> make_controller(const std::string& name, const DualArmModel& model,
                                            const ParameterList& overrides = {});

const std::vector<std::string>& controller_names();

}  // namespace cartpush
