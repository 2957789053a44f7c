#include "cartpush/arm_drive.hpp"

#include <algorithm>

namespace cartpush {

ArmDrive::ArmDrive(Controller& controller, int hold_every, const Vector6d& limits, const std::array<bool, 6>& dead)
    : controller_(controller), hold_every_(hold_every), limits_(limits), dead_(dead) {}

void ArmDrive::reset() {
  ticks_ = 0;
  held_ = Impedance{};
}

const Vector6d& ArmDrive::torque(const Measurement& m, const Reference& ref, double dt) {
  controller_.step(m, ref, dt, false);
  if (ticks_ % hold_every_ == 0) {  // a CAN cycle: the motors get the new command
    held_ = controller_.impedance();
    ++can_updates_;
  }
  ++ticks_;
  for (int i = 0; i < 6; ++i) {
    const double law = held_.kp * (held_.q_d[i] - m.q[i]) + held_.kd * (held_.dq_d[i] - m.dq[i]) + held_.tau_ff[i];
    tau_[i] = dead_[i] ? 0.0 : std::min(std::max(law, -limits_[i]), limits_[i]);
  }
  controller_.observe(tau_, dt);
  return tau_;
}

void drive_steps(ArmDrive& drive, const ArmPhysics& p, Eigen::Vector3d& z, const Eigen::Vector2d& rates,
                 const Eigen::Vector2d& bounds, double grasp_width, double dt, int n, double& t) {
  Measurement m;
  Reference ref;
  ref.grasp_width = grasp_width;
  const double step1 = rates[0] * dt, step2 = rates[1] * dt;
  for (int k = 0; k < n; ++k) {
    z[0] = std::min(std::max(z[0] + step1, -bounds[0]), bounds[0]);
    z[1] = std::min(std::max(z[1] + step2, -bounds[1]), bounds[1]);
    for (int i = 0; i < 6; ++i) m.q[i] = p.qpos[p.arm_qpos[i]], m.dq[i] = p.qvel[p.arm_dof[i]];
    ref.z = z;
    const Vector6d& tau = drive.torque(m, ref, dt);
    for (int i = 0; i < 6; ++i) p.ctrl[p.arm_act[i]] = tau[i];
    p.step(p.model, p.data);
    t += dt;
  }
}

}  // namespace cartpush
