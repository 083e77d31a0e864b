// Controllers without a gait: the joints held by the PD of eq. (21), no torque,
// or a torque set from outside and held.
//
// Python counterpart: hopperpin/control/passive.py. Same expressions. Both are compiled
// controllers (src/control/registry.hpp lists the members every one has); their memory
// is the seam's "joint_hold" and "held_torque" (hopperpin/seam.py).
#pragma once

#include <algorithm>
#include <vector>

#include "control/hopping.hpp"
#include "control/memory.hpp"

namespace hopperpin {

// The angles a JointHold holds.
struct JointHoldMemory {
  HOPPERPIN_MEMORY_STRUCT(HOPPERPIN_MEMORY_JOINT_HOLD)
};

class JointHold {
 public:
  using Memory = JointHoldMemory;

  // From {"angles": 3 angles or None (hold those at reset), "kp": K_p, "kd": K_d}.
  template <class Reader>
  static JointHold from_params(const Robot*, Reader& f) {
    JointHold c;
    c.fixed_ = !f.is_none("angles");
    if (c.fixed_) {
      const std::vector<double> a = f.numbers("angles", 3);
      std::copy(a.begin(), a.end(), c.fixed_angles_);
    }
    c.kp_ = f.num("kp");
    c.kd_ = f.num("kd");
    return c;
  }

  void attach(const Terrain*, ChainCache*) {}
  void reset(double, const double* q, const double*) {
    const double* from = fixed_ ? fixed_angles_ : q + 3;
    memory_.angle1 = from[0];
    memory_.angle2 = from[1];
    memory_.angle3 = from[2];
  }
  void compute(double, const double* q, const double* v, pinocchio::Data&,
               ControlOutput& out) const {
    const double angles[3] = {memory_.angle1, memory_.angle2, memory_.angle3};
    for (int i = 0; i < 3; ++i) out.tau[i] = kp_ * (angles[i] - q[3 + i]) - kd_ * v[3 + i];
    auto& G = out.torque_velocity_jacobian;
    for (auto& row : G) std::fill(std::begin(row), std::end(row), 0.0);
    for (int i = 0; i < 3; ++i) G[i][3 + i] = -kd_;
  }
  bool has_event() const { return false; }
  double event_value(const double*, const double*) const { return 1.0; }
  std::vector<double> memory() const { return memory_vector(memory_); }
  void set_memory(const std::vector<double>& values) {
    set_memory_vector(memory_, values, "JointHold");
  }

 private:
  bool fixed_ = false;  // false: hold the angles at reset
  double fixed_angles_[3] = {0.0, 0.0, 0.0};
  double kp_ = 0.0, kd_ = 0.0;
  JointHoldMemory memory_;
};

// Nothing to remember: the torque is set from outside.
struct HeldTorqueMemory {
  HOPPERPIN_MEMORY_STRUCT(HOPPERPIN_MEMORY_HELD_TORQUE)
};

// Zero torque (a limp robot) is HeldTorque with its torque left at zero.
class HeldTorque {
 public:
  using Memory = HeldTorqueMemory;

  // From {"torque": the 3 torques}.
  template <class Reader>
  static HeldTorque from_params(const Robot*, Reader& f) {
    HeldTorque c;
    const std::vector<double> tau = f.numbers("torque", 3);
    std::copy(tau.begin(), tau.end(), c.torque);
    return c;
  }

  void attach(const Terrain*, ChainCache*) {}
  void reset(double, const double*, const double*) {}
  void compute(double, const double*, const double*, pinocchio::Data&, ControlOutput& out) const {
    std::copy(torque, torque + 3, out.tau);
    auto& G = out.torque_velocity_jacobian;
    for (auto& row : G) std::fill(std::begin(row), std::end(row), 0.0);
  }
  bool has_event() const { return false; }
  double event_value(const double*, const double*) const { return 1.0; }
  std::vector<double> memory() const { return memory_vector(memory_); }
  void set_memory(const std::vector<double>& values) {
    set_memory_vector(memory_, values, "HeldTorque");
  }

  double torque[3] = {0.0, 0.0, 0.0};  // set from outside (set_torque, set_torques)

 private:
  HeldTorqueMemory memory_;
};

}  // namespace hopperpin
