// The pieces of the linearly implicit step: the pressing points it carries through its
// iterations, the ground law's linearisation assembled into the step's linear system,
// the end-of-step forces and branches, and the Gaussian elimination that solves it.
//
// Python counterpart: hopperpin/engine/implicit.py, where they are documented. Same
// operations in the same order.
#pragma once

#include <cmath>
#include <utility>

#include "engine/integrators.hpp"
#include "world/contact.hpp"

namespace hopperpin {

struct ImplicitPoint {
  double frame[4];  // t_x, t_z, n_x, n_z
  double J_t[6], J_n[6];
  double v_n;
  double f_t, f_n;  // f_t becomes the trial force of a point that leaves the cone
  bool active, slip;
  double solved[2] = {0.0, 0.0};
  int mode() const { return !active ? kFree : (slip ? kSlip : kStick); }
};

inline void implicit_points(const double forces[4], const double normals[4], const int modes[2],
                            const double v[6], const Lever levers[2], ImplicitPoint points[2]) {
  for (int i = 0; i < 2; ++i) {
    ImplicitPoint& p = points[i];
    const double r_x = levers[i].x, r_z = levers[i].z;
    const double n_x = normals[2 * i], n_z = normals[2 * i + 1];
    const double t_x = n_z, t_z = -n_x;
    p.frame[0] = t_x;
    p.frame[1] = t_z;
    p.frame[2] = n_x;
    p.frame[3] = n_z;
    const double jx[6] = {1.0, 0.0, r_z, 0.0, 0.0, 0.0};
    const double jz[6] = {0.0, 1.0, -r_x, 0.0, 0.0, 0.0};
    for (int k = 0; k < 6; ++k) {
      p.J_t[k] = t_x * jx[k] + t_z * jz[k];
      p.J_n[k] = n_x * jx[k] + n_z * jz[k];
    }
    const double px = v[0] + r_z * v[2], pz = v[1] - r_x * v[2];
    const double fx = forces[2 * i], fz = forces[2 * i + 1];
    p.v_n = n_x * px + n_z * pz;
    p.f_t = fx * t_x + fz * t_z;
    p.f_n = fx * n_x + fz * n_z;
    p.active = p.f_n > 0.0;
    p.slip = modes[i] == kSlip;
    p.solved[0] = p.solved[1] = 0.0;
  }
}

inline void add_contact_terms(double A[6][6], double b[6], const ImplicitPoint& p,
                              const ForceLinearisation& lin, double dt) {
  const double k_n = lin.normal_position * dt + lin.normal_velocity;
  const double f_n = p.f_n + lin.normal_position * dt * p.v_n;
  for (int r = 0; r < 6; ++r) {
    b[r] += f_n * p.J_n[r];
    for (int c = 0; c < 6; ++c) A[r][c] += p.J_n[r] * (k_n * p.J_n[c]);
  }
  if (p.slip) {
    const double ratio = lin.tangential_per_normal;
    for (int r = 0; r < 6; ++r) {
      b[r] += ratio * f_n * p.J_t[r];
      for (int c = 0; c < 6; ++c) A[r][c] += ratio * (p.J_t[r] * (k_n * p.J_n[c]));
    }
  } else {
    const double k_t = lin.tangential_velocity;
    for (int r = 0; r < 6; ++r) {
      b[r] += p.f_t * p.J_t[r];
      for (int c = 0; c < 6; ++c) A[r][c] += k_t * (p.J_t[r] * p.J_t[c]);
    }
  }
}

// True, and the point's branch changed, if its end-of-step forces leave the branch.
inline bool end_forces(ImplicitPoint& p, const ForceLinearisation& lin, const Lever& lever,
                       const double dv[6], double dt, double mu) {
  const double r_x = lever.x, r_z = lever.z;
  const double t_x = p.frame[0], t_z = p.frame[1], n_x = p.frame[2], n_z = p.frame[3];
  const double px = dv[0] + r_z * dv[2], pz = dv[1] - r_x * dv[2];
  const double k_n = lin.normal_position * dt + lin.normal_velocity;
  const double f_n = (p.f_n + lin.normal_position * dt * p.v_n) + k_n * (n_x * px + n_z * pz);
  if (f_n < 0.0) {
    p.active = false;
    return true;
  }
  double f_t;
  if (p.slip) {
    f_t = lin.tangential_per_normal * f_n;
  } else {
    f_t = p.f_t + lin.tangential_velocity * (t_x * px + t_z * pz);
    if (std::abs(f_t) > mu * f_n) {
      p.slip = true;
      p.f_t = f_t;
      return true;
    }
  }
  p.solved[0] = f_t;
  p.solved[1] = f_n;
  return false;
}

inline void implicit_end_state(const ImplicitPoint points[2], const Lever levers[2],
                               const double v[6], const double dv[6], double dt,
                               double forces[4], double ground[4], int modes[2]) {
  for (int i = 0; i < 2; ++i) {
    const ImplicitPoint& p = points[i];
    const double t_x = p.frame[0], t_z = p.frame[1], n_x = p.frame[2], n_z = p.frame[3];
    const double f_t = p.active ? p.solved[0] : 0.0;
    const double f_n = p.active ? p.solved[1] : 0.0;
    forces[2 * i] = f_t * t_x + f_n * n_x;
    forces[2 * i + 1] = f_t * t_z + f_n * n_z;
    modes[i] = p.mode();
    if (p.active) {
      const double r_x = levers[i].x, r_z = levers[i].z;
      const double ex = (v[0] + dv[0]) + r_z * (v[2] + dv[2]);
      const double ez = (v[1] + dv[1]) - r_x * (v[2] + dv[2]);
      ground[2 * i + 1] += dt * (n_x * ex + n_z * ez);
      if (!p.slip) {
        const double px = dv[0] + r_z * dv[2], pz = dv[1] - r_x * dv[2];
        ground[2 * i] += dt * (t_x * px + t_z * pz);
      }
    }
  }
}

// x with A x = b by Gaussian elimination with partial pivoting (A, b modified;
// the solution is left in b).
inline void solve_linear(double A[6][6], double b[6]) {
  const int n = 6;
  for (int col = 0; col < n; ++col) {
    int pivot = col;
    for (int row = col + 1; row < n; ++row) {
      if (std::abs(A[row][col]) > std::abs(A[pivot][col])) pivot = row;
    }
    if (pivot != col) {
      for (int k = 0; k < n; ++k) std::swap(A[col][k], A[pivot][k]);
      std::swap(b[col], b[pivot]);
    }
    const double inv = A[col][col];
    for (int row = col + 1; row < n; ++row) {
      const double factor = A[row][col] / inv;
      if (factor != 0.0) {
        for (int k = col; k < n; ++k) A[row][k] -= factor * A[col][k];
        b[row] -= factor * b[col];
      }
    }
  }
  for (int col = n - 1; col >= 0; --col) {
    double s = b[col];
    for (int k = col + 1; k < n; ++k) s -= A[col][k] * b[k];
    b[col] = s / A[col][col];
  }
}

}  // namespace hopperpin
