// The actuation path of the real robot, in simulation: the arm controller at its rate, its
// impedance command reaching the motors only at CAN ticks (every hold_every control ticks),
// and each motor applying kp (q_d - q) + kd (dq_d - dq) + tau_ff, saturated at its torque
// limit, at every physics step; a switched-off arm's motors give no torque. The observers
// are told the torque the motors apply (the held command at the current state), not the
// controller's new command.
#pragma once

#include <array>

#include "cartpush/controllers.hpp"

namespace cartpush {

class ArmDrive {
 public:
  // `limits`: each motor's torque limit (> 0); `dead`: the motors that give no torque.
  ArmDrive(Controller& controller, int hold_every, const Vector6d& limits, const std::array<bool, 6>& dead);

  // One control tick at the measurement m: the joint torques the motors apply until the next.
  const Vector6d& torque(const Measurement& m, const Reference& ref, double dt);
  // The next tick is a CAN tick again; nothing is held until then.
  void reset();

  const Impedance& held() const { return held_; }  // what the motors apply, as last sent
  long ticks() const { return ticks_; }
  long can_updates() const { return can_updates_; }
  int hold_every() const { return hold_every_; }

 private:
  Controller& controller_;
  int hold_every_;
  Vector6d limits_;
  std::array<bool, 6> dead_;
  Impedance held_;
  Vector6d tau_ = Vector6d::Zero();
  long ticks_ = 0, can_updates_ = 0;
};

// The MuJoCo library's mj_step, as the mujoco package loaded it: the physics is stepped from
// C++ without MuJoCo's headers (mjModel and mjData stay opaque; the arrays below are views
// into the mjData the caller owns).
using MjStep = void (*)(const void* model, void* data);

// The views into mjData the plant's inner steps read and write, and where the arms are in them.
struct ArmPhysics {
  MjStep step = nullptr;
  const void* model = nullptr;
  void* data = nullptr;
  const double* qpos = nullptr;
  const double* qvel = nullptr;
  double* ctrl = nullptr;
  std::array<int, 6> arm_qpos{}, arm_dof{}, arm_act{};
};

// n physics steps of dt: each integrates the arm reference z's (theta1, theta2) by `rates`
// (held inside +-bounds), gives the drive's torques at the measured joints to the arm
// actuators, and steps MuJoCo; t advances by dt a step. The base's wheels and any applied
// force keep what the caller set.
void drive_steps(ArmDrive& drive, const ArmPhysics& physics, Eigen::Vector3d& z, const Eigen::Vector2d& rates,
                 const Eigen::Vector2d& bounds, double grasp_width, double dt, int n, double& t);

}  // namespace cartpush
