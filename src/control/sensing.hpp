// What a controller senses of the robot, and the leg's inverse kinematics.
//
// Python counterpart: hopperpin/control/sensing.py (LegSensor,
// leg_inverse_kinematics). Same expressions in the same order, so that the two
// agree bit for bit (the build disables floating-point contraction).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>

#include "robot/chain.hpp"
#include "robot/robot.hpp"
#include "world/terrain.hpp"

namespace hopperpin {

struct LegSensor {
  double leg[2] = {0.0, 0.0};           // hip - ankle, world [m]
  double hip_velocity[2] = {0.0, 0.0};  // [m/s]
  double jacobian[2][2] = {{0.0, 0.0}, {0.0, 0.0}};
  double sole_heights[2] = {0.0, 0.0};
  double sole_z[2] = {0.0, 0.0};  // world z of the soles [m]
  double com[2] = {0.0, 0.0};
  double com_velocity[2] = {0.0, 0.0};

  // terrain: the ground the foot switch senses (sole heights are the soles'
  // signed distances to it); null: flat, z = 0. A second update at the same state
  // (the event value at a step's end, then the controller at the next step's
  // start) finds everything already there.
  void update(const Robot& r, const double* q, const double* v, const Terrain* terrain,
              ChainCache* cache = nullptr) {
    // Bit for bit: -0.0 is not 0.0 here.
    if (valid_ && terrain == terrain_ && std::memcmp(q, q_, sizeof q_) == 0 &&
        std::memcmp(v, v_, sizeof v_) == 0) {
      return;
    }
    std::copy(q, q + 6, q_);
    std::copy(v, v + 6, v_);
    terrain_ = terrain;
    valid_ = true;
    const ChainState& s = cache != nullptr ? cache->at(r, q, v) : evaluate_chain(r, q, v, true);
    leg[0] = s.leg.x;
    leg[1] = s.leg.z;
    hip_velocity[0] = s.hip_velocity.x;
    hip_velocity[1] = s.hip_velocity.z;
    jacobian[0][0] = s.leg.z;
    jacobian[1][0] = -s.leg.x;
    jacobian[0][1] = s.hip_offset.z;
    jacobian[1][1] = -s.hip_offset.x;
    const double x = q[0], z = q[1];
    for (int i = 0; i < 2; ++i) {
      sole_z[i] = z + s.soles[i].z;
      sole_heights[i] = terrain == nullptr ? z + s.soles[i].z
                                           : terrain->locate(x + s.soles[i].x, z + s.soles[i].z).distance;
    }
    com[0] = s.com.x;
    com[1] = s.com.z;
    com_velocity[0] = s.com_velocity.x;
    com_velocity[1] = s.com_velocity.z;
  }

 private:
  double q_[6] = {0.0}, v_[6] = {0.0};  // the state of the last update
  const Terrain* terrain_ = nullptr;
  bool valid_ = false;
};

// Absolute shank and thigh angles that put the hip at (dx, dz) from the ankle.
inline void leg_inverse_kinematics(double dx, double dz, double l1, double l2, double& psi1,
                                   double& psi2) {
  double L = std::sqrt(dx * dx + dz * dz);
  L = std::min(std::max(L, std::abs(l1 - l2) + 1e-9), l1 + l2 - 1e-9);
  const double alpha = std::atan2(dx, dz);
  const double gamma1 = std::acos((l1 * l1 + L * L - l2 * l2) / (2.0 * l1 * L));
  const double gamma2 = std::acos((l2 * l2 + L * L - l1 * l1) / (2.0 * l2 * L));
  psi1 = alpha + gamma1;
  psi2 = alpha - gamma2;
}

}  // namespace hopperpin
