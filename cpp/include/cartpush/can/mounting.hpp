// How a motor drives its joint, and the one place where the host turns joint values into
// motor values and back. A motor mounted mirrored turns the other way (`direction` -1), one
// behind a belt or gear stage turns `gear_ratio` times per joint turn, and its encoder reads
// `offset` (rad, motor side) when the joint is at the URDF's zero:
//   p_motor = offset + direction * gear_ratio * q           v_motor = direction * gear_ratio * dq
//   tau_joint = direction * gear_ratio * tau_motor           (an ideal stage: power is kept)
//   kp_motor = kp_joint / gear_ratio^2, kd alike             (the same stiffness seen at the joint)
// Everything the motor group sends goes through to_motor and every reply (enter, exit and
// set-zero replies too) through to_joint: a sign flip applied to commands only is the classic
// bring-up bug of these motors.
#pragma once

#include "cartpush/can/mit_protocol.hpp"

namespace cartpush::can {

struct Mounting {
  int direction = 1;        // +1 or -1
  double gear_ratio = 1.0;  // motor turns per joint turn, > 0
  double offset = 0.0;      // rad: the motor's reading at the joint's zero

  double scale() const { return direction * gear_ratio; }
  MitCommand to_motor(const MitCommand& joint) const {
    const double s = scale(), g2 = gear_ratio * gear_ratio;
    return {offset + s * joint.p, s * joint.v, joint.kp / g2, joint.kd / g2, joint.tau / s};
  }
  double position_to_joint(double p_motor) const { return (p_motor - offset) / scale(); }
  double position_to_motor(double q) const { return offset + scale() * q; }
  // A reply's position, velocity and torque, in place.
  void to_joint(double& p, double& v, double& tau) const {
    const double s = scale();
    p = position_to_joint(p), v /= s, tau *= s;
  }
  bool identity() const { return direction == 1 && gear_ratio == 1.0 && offset == 0.0; }
};

}  // namespace cartpush::can
