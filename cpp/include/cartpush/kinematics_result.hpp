// How a kinematics call went. Returned by value: the control loop never throws.
#pragma once

#include <string>

namespace cartpush {

enum class KinematicsStatus {
  kOk = 0,
  kOutOfReach,    // a wrist outside the annulus the arm can reach
  kJointLimit,    // a joint angle outside its limits
  kInvalidInput,  // psi with R <= 0 or L <= 0 (psi_index set), or an elbow other than +/-1
};

struct KinematicsResult {
  KinematicsStatus status = KinematicsStatus::kOk;
  int joint = -1;      // index into q (0..5) for kJointLimit; arm's first joint for kOutOfReach
  double value = 0.0;  // the offending angle (rad) or wrist distance (m)
  double lower = 0.0;  // the bound it violated
  double upper = 0.0;
  int psi_index = -1;  // for kInvalidInput on psi: 2 (R) or 3 (L)

  bool ok() const { return status == KinematicsStatus::kOk; }
  // One line naming the problem; uses joint_names[joint] when given (6 names).
  std::string message(const std::string* joint_names = nullptr) const;
};

}  // namespace cartpush
