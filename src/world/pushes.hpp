// Pushes: external force pulses on the body, timed by the clock or by the gait.
//
// Python counterpart: hopperpin/world/pushes.py (PushSchedule, generalized_push).
#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include "generated/seam.hpp"  // kPhaseCount
#include "robot/chain.hpp"

namespace hopperpin {

struct PushSpec {
  double force[2] = {0.0, 0.0};
  double duration = 0.0;
  double start = std::numeric_limits<double>::quiet_NaN();  // NaN: timed by the phase
  int phase = -1;  // a code of kPushPhaseNames; -1: timed by start
  long hop = 1;
  double delay = 0.0;
};

class PushSchedule {
 public:
  PushSchedule() = default;
  explicit PushSchedule(std::vector<PushSpec> pushes) : pushes_(std::move(pushes)) {
    for (const PushSpec& p : pushes_) starts_.push_back(p.start);
  }
  bool empty() const { return pushes_.empty(); }

  void observe_phase(double t, int phase) {
    const int previous = phase_;
    phase_ = phase;
    if (previous < 0 || phase == previous || phase < 0 || phase >= kPushPhaseCount) return;
    entries_[phase] += 1;
    for (std::size_t i = 0; i < pushes_.size(); ++i) {
      const PushSpec& p = pushes_[i];
      if (p.phase == phase && p.hop == entries_[phase] && std::isnan(starts_[i])) {
        starts_[i] = t + p.delay;
      }
    }
  }

  void force(double t, double& fx, double& fz) const {
    fx = 0.0;
    fz = 0.0;
    for (std::size_t i = 0; i < pushes_.size(); ++i) {
      const double start = starts_[i];
      if (start <= t && t < start + pushes_[i].duration) {
        fx += pushes_[i].force[0];
        fz += pushes_[i].force[1];
      }
    }
  }

 private:
  std::vector<PushSpec> pushes_;
  std::vector<double> starts_;
  long entries_[kPushPhaseCount] = {};
  int phase_ = -1;
};

// Q = J^T f of a force at the body's centre of mass (generalized_push).
inline void generalized_push(const ChainState& s, double fx, double fz, double Q[6]) {
  const double r_x = s.body_centre.x, r_z = s.body_centre.z;
  const double k_x = s.knee.x, k_z = s.knee.z;
  const double l_x = s.leg.x, l_z = s.leg.z;
  const double ankle = fx * r_z - fz * r_x;
  Q[0] = fx;
  Q[1] = fz;
  Q[2] = ankle;
  Q[3] = ankle;
  Q[4] = fx * (r_z - k_z) - fz * (r_x - k_x);
  Q[5] = fx * (r_z - l_z) - fz * (r_x - l_x);
}

}  // namespace hopperpin
