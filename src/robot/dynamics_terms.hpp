// The flight feedforward's inverse dynamics from M and h, in plain doubles.
//
// Python counterpart: hopperpin.robot.dynamics.flight_torques_from_terms. Every
// product and sum in the same order.
#pragma once

#include <Eigen/Core>

namespace hopperpin {

// M: the symmetrised joint-space inertia (6 x 6), h = C + G, a_j the wanted
// joint accelerations; writes the three joint torques.
template <typename MatrixType, typename VectorType>
inline void flight_torques_from_terms(const MatrixType& M, const VectorType& h, const double a_j[3],
                                      double tau[3]) {
  double r[3];
  for (int i = 0; i < 3; ++i) {
    r[i] = M(i, 3) * a_j[0] + M(i, 4) * a_j[1] + M(i, 5) * a_j[2] + h[i];
  }
  const double a = M(0, 0), b = M(0, 1), c = M(0, 2);
  const double d = M(1, 0), e = M(1, 1), f = M(1, 2);
  const double g = M(2, 0), k = M(2, 1), m = M(2, 2);
  const double A = e * m - f * k, B = f * g - d * m, C = d * k - e * g;
  const double det = a * A + b * B + c * C;
  const double r0 = r[0], r1 = r[1], r2 = r[2];
  double qdd[6];
  qdd[0] = -(r0 * A + r1 * (c * k - b * m) + r2 * (b * f - c * e)) / det;
  qdd[1] = -(r0 * B + r1 * (a * m - c * g) + r2 * (c * d - a * f)) / det;
  qdd[2] = -(r0 * C + r1 * (b * g - a * k) + r2 * (a * e - b * d)) / det;
  qdd[3] = a_j[0];
  qdd[4] = a_j[1];
  qdd[5] = a_j[2];
  for (int i = 3; i < 6; ++i) {
    tau[i - 3] = M(i, 0) * qdd[0] + M(i, 1) * qdd[1] + M(i, 2) * qdd[2] + M(i, 3) * qdd[3] +
                 M(i, 4) * qdd[4] + M(i, 5) * qdd[5] + h[i];
  }
}

}  // namespace hopperpin
