// The two ZMP estimates at one instant, in plain doubles.
//
// Python counterpart: hopperpin.robot.zmp.center_of_pressure_at and point_mass_zmp_at.
#pragma once

#include <cmath>
#include <limits>

#include "generated/seam.hpp"  // kMinNormalForce
#include "robot/robot.hpp"

namespace hopperpin {

inline double center_of_pressure_at(Point2 heel, Point2 toe, const double forces[4]) {
  const double sx = toe.x - heel.x, sz = toe.z - heel.z;
  const double length = std::sqrt(sx * sx + sz * sz);
  const double ex = sx / length, ez = sz / length;
  const double w1 = forces[0] * -ez + forces[1] * ex;
  const double w2 = forces[2] * -ez + forces[3] * ex;
  const double total = w1 + w2;
  if (!(total > kMinNormalForce)) return std::numeric_limits<double>::quiet_NaN();
  const double share = w2 / total;
  if (share <= 0.5) return heel.x + share * (toe.x - heel.x);
  return toe.x - (1.0 - share) * (toe.x - heel.x);
}

inline double point_mass_zmp_at(double x_c, double z_c, double xdd_c, double zdd_c,
                                double gravity) {
  const double denominator = zdd_c + gravity;
  if (denominator == 0.0) return std::numeric_limits<double>::quiet_NaN();
  return x_c - xdd_c * z_c / denominator;
}

}  // namespace hopperpin
