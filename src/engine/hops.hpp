// The hop cycles of a run, recorded from every physics step.
//
// Python counterpart: hopperpin/engine/hops.py (HopRecorder), the readable reference,
// where every figure is defined. Same operations in the same order. The record's fields
// and their order are the seam's (hopperpin/seam.py HOP_FIELDS): a hop is filled by
// name and flattened in that order.
#pragma once

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "generated/seam.hpp"  // HOPPERPIN_HOP_FIELDS, kHopFields
#include "robot/chain.hpp"
#include "robot/robot.hpp"
#include "robot/zmp.hpp"

namespace hopperpin {

// One hop record by field name; a field left unset stays NaN (the twin tests see it).
struct HopRow {
#define HOPPERPIN_HOP_MEMBER(name) double name = std::numeric_limits<double>::quiet_NaN();
  HOPPERPIN_HOP_FIELDS(HOPPERPIN_HOP_MEMBER)
#undef HOPPERPIN_HOP_MEMBER
};

struct LineFit {
  double origin = 0.0;
  long n = 0;
  double st = 0.0, sx = 0.0, stt = 0.0, stx = 0.0;
  double first = std::numeric_limits<double>::quiet_NaN();
  double last = std::numeric_limits<double>::quiet_NaN();

  explicit LineFit(double o = 0.0) : origin(o) {}
  void add(double t, double x) {
    const double u = t - origin;
    n += 1;
    st += u;
    sx += x;
    stt += u * u;
    stx += u * x;
    if (n == 1) first = u;
    last = u;
  }
  double travel() const {
    if (n <= 2) return std::numeric_limits<double>::quiet_NaN();
    const double nn = static_cast<double>(n);
    const double denominator = nn * stt - st * st;
    if (!(denominator > 0.0)) return std::numeric_limits<double>::quiet_NaN();
    return (nn * stx - st * sx) / denominator * (last - first);
  }
};

class HopRecorder {
 public:
  HopRecorder() = default;
  HopRecorder(const Robot* r, double load_fraction)
      : r_(r),
        heel_(r->contact_points[0].x),
        toe_(r->contact_points[1].x),
        gravity_(r->gravity),
        load_(load_fraction * r->total_mass * r->gravity),
        load_fraction_(load_fraction) {}

  // One step's end; returns the fraction of the step at which the flight's apex
  // fell if it was passed in this step, NaN otherwise.
  // s: the chain at (q, v) (evaluate_chain).
  double observe(double t, const double* q, const double* v, const double* a, const double* tau,
                 const double* forces, int phase, const ChainState& s) {
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double x = q[0], z = q[1];
    const double hip_x = x + s.leg.x, hip_z = z + s.leg.z;
    const double hip_vx = s.hip_velocity.x, hip_vz = s.hip_velocity.z;
    const bool started = phase != 0 && phase_ == 0;
    if (started) {
      close(t, hip_x);
      cycle_ = Cycle(t, hip_x, q[2]);
      has_cycle_ = true;
    } else if (phase == 0 && phase_ > 0 && has_cycle_) {
      if (std::isnan(cycle_.liftoff)) cycle_.liftoff = t;
    }
    phase_ = phase;
    double apex = nan;
    const bool had_previous = has_previous_;
    const double t0 = prev_t_, vz0 = prev_vz_, vx0 = prev_vx_;
    const int phase0 = prev_phase_;
    prev_t_ = t;
    prev_vz_ = hip_vz;
    prev_vx_ = hip_vx;
    prev_phase_ = phase;
    has_previous_ = true;
    if (!has_cycle_) return nan;
    Cycle& c = cycle_;
    for (int j = 0; j < 3; ++j) c.peak[j] = std::max(c.peak[j], std::abs(tau[j]));
    if (phase == 0) {
      if (!std::isnan(c.liftoff)) {
        c.apex_height = std::max(c.apex_height, hip_z);
        if (std::isnan(c.apex_time) && had_previous) {
          if (phase0 == 0 && vz0 > 0.0 && hip_vz <= 0.0) {
            const double theta = vz0 / (vz0 - hip_vz);
            c.apex_time = t0 + theta * (t - t0);
            c.apex_speed = vx0 + theta * (hip_vx - vx0);
            apex = theta;
          }
        }
      }
      return apex;
    }
    const double total = forces[1] + forces[3];
    if (!(total >= load_)) return nan;
    const Point2 heel{x + s.soles[0].x, z + s.soles[0].z};
    const Point2 toe{x + s.soles[1].x, z + s.soles[1].z};
    const double cop = center_of_pressure_at(heel, toe, forces) - x;
    c.cop_min = std::min(c.cop_min, cop);
    c.cop_max = std::max(c.cop_max, cop);
    c.cop_fit.add(t, cop);
    if (forces[1] > 0.0 && forces[3] > 0.0) {
      c.cop_margin = std::min({c.cop_margin, cop - heel_, toe_ - cop});
    }
    const Point2 acc = hip_acceleration(s, a);
    if (!(acc.z + gravity_ >= load_fraction_ * gravity_)) return nan;
    const double pm = point_mass_zmp_at(hip_x, hip_z, acc.x, acc.z, gravity_) - x;
    if (!std::isfinite(pm)) return nan;
    c.pm_count += 1;
    c.pm_min = std::min(c.pm_min, pm);
    c.pm_max = std::max(c.pm_max, pm);
    c.pm_margin = std::min({c.pm_margin, pm - heel_, toe_ - pm});
    if (pm < heel_ || pm > toe_) {
      c.pm_outside = true;
      c.pm_inside_since = nan;
      c.pm_fit = LineFit(c.t);
    } else {
      if (std::isnan(c.pm_inside_since)) c.pm_inside_since = t;
      c.pm_fit.add(t, pm);
    }
    return nan;
  }

  // Complete hops, flat: kHopFields per hop, in the order of HOPPERPIN_HOP_FIELDS.
  std::vector<double> records;
  long count() const { return static_cast<long>(records.size() / kHopFields); }

 private:
  struct Cycle {
    double t = 0.0, x_hip = 0.0, beta = 0.0;
    double liftoff = std::numeric_limits<double>::quiet_NaN();
    double apex_time = std::numeric_limits<double>::quiet_NaN();
    double apex_speed = std::numeric_limits<double>::quiet_NaN();
    double apex_height = -std::numeric_limits<double>::infinity();
    double peak[3] = {0.0, 0.0, 0.0};
    double cop_min = std::numeric_limits<double>::infinity();
    double cop_max = -std::numeric_limits<double>::infinity();
    double cop_margin = std::numeric_limits<double>::infinity();
    LineFit cop_fit;
    double pm_min = std::numeric_limits<double>::infinity();
    double pm_max = -std::numeric_limits<double>::infinity();
    double pm_margin = std::numeric_limits<double>::infinity();
    long pm_count = 0;
    bool pm_outside = false;
    double pm_inside_since = std::numeric_limits<double>::quiet_NaN();
    LineFit pm_fit;
    Cycle() = default;
    Cycle(double t0, double x0, double b) : t(t0), x_hip(x0), beta(b), cop_fit(t0), pm_fit(t0) {}
  };

  static double finite_or_nan(double x) {
    return std::isfinite(x) ? x : std::numeric_limits<double>::quiet_NaN();
  }

  void close(double t, double hip_x) {
    if (!has_cycle_) return;
    const Cycle& c = cycle_;
    if (std::isnan(c.liftoff)) return;
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double stride = hip_x - c.x_hip;
    const double inside_after =
        c.pm_count == 0 ? nan : (!c.pm_outside ? 0.0 : c.pm_inside_since - c.t);
    HopRow row;
    row.index = static_cast<double>(count() + 1);
    row.touchdown_time = c.t;
    row.liftoff_time = c.liftoff;
    row.next_touchdown_time = t;
    row.stance_duration = c.liftoff - c.t;
    row.flight_duration = t - c.liftoff;
    row.apex_time = c.apex_time;
    row.apex_height = finite_or_nan(c.apex_height);
    row.apex_speed = c.apex_speed;
    row.stride_length = stride;
    row.mean_speed = stride / (t - c.t);
    row.beta_at_touchdown = c.beta;
    row.zmp_cop_min = finite_or_nan(c.cop_min);
    row.zmp_cop_max = finite_or_nan(c.cop_max);
    row.zmp_point_mass_min = finite_or_nan(c.pm_min);
    row.zmp_point_mass_max = finite_or_nan(c.pm_max);
    row.cop_margin = finite_or_nan(c.cop_margin);
    row.point_mass_margin = finite_or_nan(c.pm_margin);
    row.point_mass_inside_after = inside_after;
    row.zmp_travel = c.cop_fit.travel();
    row.point_mass_travel = c.pm_fit.travel();
    row.peak_torque_ankle = c.peak[0];
    row.peak_torque_knee = c.peak[1];
    row.peak_torque_hip = c.peak[2];
#define HOPPERPIN_HOP_APPEND(name) records.push_back(row.name);
    HOPPERPIN_HOP_FIELDS(HOPPERPIN_HOP_APPEND)
#undef HOPPERPIN_HOP_APPEND
  }

  const Robot* r_ = nullptr;
  double heel_ = 0.0, toe_ = 0.0, gravity_ = 0.0, load_ = 0.0, load_fraction_ = 0.0;
  Cycle cycle_;
  bool has_cycle_ = false;
  int phase_ = -1;
  bool has_previous_ = false;
  double prev_t_ = 0.0, prev_vz_ = 0.0, prev_vx_ = 0.0;
  int prev_phase_ = -1;
};

}  // namespace hopperpin
