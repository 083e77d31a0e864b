// Controllers without a gait: the joints held by the PD of eq. (21), no torque,
// or a torque set from outside and held.
//
// Python counterpart: hopperpin/control/passive.py. Same expressions.
#pragma once

#include <algorithm>

#include "control/hopping.hpp"

namespace hopperpin {

struct JointHold {
  double angles[3] = {0.0, 0.0, 0.0};
  bool fixed = false;  // false: hold the angles at reset
  double kp = 0.0, kd = 0.0;

  void reset(const double* q) {
    if (!fixed) std::copy(q + 3, q + 6, angles);
  }
  void compute(const double* q, const double* v, ControlOutput& out) const {
    for (int i = 0; i < 3; ++i) out.tau[i] = kp * (angles[i] - q[3 + i]) - kd * v[3 + i];
    auto& G = out.torque_velocity_jacobian;
    for (auto& row : G) std::fill(std::begin(row), std::end(row), 0.0);
    for (int i = 0; i < 3; ++i) G[i][3 + i] = -kd;
  }
};

// Zero torque (a limp robot) is HeldTorque with its torque left at zero.
struct HeldTorque {
  double torque[3] = {0.0, 0.0, 0.0};

  void compute(ControlOutput& out) const {
    std::copy(torque, torque + 3, out.tau);
    auto& G = out.torque_velocity_jacobian;
    for (auto& row : G) std::fill(std::begin(row), std::end(row), 0.0);
  }
};

}  // namespace hopperpin
