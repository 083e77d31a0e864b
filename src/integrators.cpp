#include "integrators.hpp"

#include <algorithm>
#include <utility>

#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

namespace hopperpin {

namespace {
using ConstRef = Eigen::Ref<const Eigen::VectorXd>;
}

void semi_implicit_acceleration(const Robot& r, pinocchio::Data& data, StepState& st,
                                const Lever levers[2], const double tau[3]) {
  const double* f = st.forces;
  Eigen::Matrix<double, 6, 1> Q;
  Q[0] = f[0] + f[2];
  Q[1] = f[1] + f[3];
  Q[2] = (f[0] * levers[0].z - f[1] * levers[0].x) + (f[2] * levers[1].z - f[3] * levers[1].x);
  Q[3] = tau[0];
  Q[4] = tau[1];
  Q[5] = tau[2];
  const Eigen::Map<const Eigen::VectorXd> q(st.q, 6), v(st.v, 6);
  const Eigen::VectorXd Qx = Q;
  const Eigen::VectorXd& a = pinocchio::aba(r.model, data, ConstRef(q), ConstRef(v), ConstRef(Qx),
                                            pinocchio::Convention::WORLD);
  for (int i = 0; i < 6; ++i) st.a[i] = a[i];
  std::copy(tau, tau + 3, st.tau);
}

void advance(StepState& st, double dt, const Lever levers[2]) {
  double v0[6];
  std::copy(st.v, st.v + 6, v0);
  for (int i = 0; i < 6; ++i) st.v[i] = st.v[i] + dt * st.a[i];
  for (int i = 0; i < 6; ++i) st.q[i] = st.q[i] + dt * st.v[i];
  bookkeep(st, v0, dt, levers);
}

void bookkeep(StepState& st, const double v0[6], double dt, const Lever levers[2]) {
  const double xd = v0[0], zd = v0[1], betad = v0[2];
  const double th1d = v0[3], th2d = v0[4], th3d = v0[5];
  const double xd1 = st.v[0], zd1 = st.v[1], betad1 = st.v[2];
  const double th1d1 = st.v[3], th2d1 = st.v[4], th3d1 = st.v[5];
  const double t1 = st.tau[0], t2 = st.tau[1], t3 = st.tau[2];
  double P_act = t1 * th1d + t2 * th2d + t3 * th3d;
  P_act += t1 * th1d1 + t2 * th2d1 + t3 * th3d1;
  st.work_actuator += 0.5 * dt * P_act;
  const double* f = st.forces;
  double P_contact = 0.0;
  for (int i = 0; i < 2; ++i) {
    const double f_x = f[2 * i], f_z = f[2 * i + 1];
    st.impulse[2 * i] += dt * f_x;
    st.impulse[2 * i + 1] += dt * f_z;
    P_contact += f_x * (xd + betad * levers[i].z) + f_z * (zd - betad * levers[i].x);
  }
  for (int i = 0; i < 2; ++i) {
    const double f_x = f[2 * i], f_z = f[2 * i + 1];
    if (f_x != 0.0 || f_z != 0.0) {
      P_contact += f_x * (xd1 + betad1 * levers[i].z) + f_z * (zd1 - betad1 * levers[i].x);
    }
  }
  st.work_contact += 0.5 * dt * P_contact;
}

void midpoint_update(const Robot& r, pinocchio::Data& data, const GroundContact& contact,
                     StepState& st, const double tau[3], double h) {
  double q0[6], v0[6], q_mid[6], v_mid[6];
  std::copy(st.q, st.q + 6, q0);
  std::copy(st.v, st.v + 6, v0);
  const double half = 0.5 * h;
  for (int i = 0; i < 6; ++i) q_mid[i] = q0[i] + half * v0[i];
  for (int i = 0; i < 6; ++i) v_mid[i] = v0[i] + half * st.a[i];
  Lever levers[2];
  contact_levers(r, q_mid[2], levers);
  const double z = q_mid[1], xd = v_mid[0], zd = v_mid[1], betad = v_mid[2];
  const double z_g[2] = {st.ground[1], st.ground[3]};
  for (int i = 0; i < 2; ++i) {
    const ContactResult c = contact.evaluate_midpoint(
        z + levers[i].z, xd + betad * levers[i].z, zd - betad * levers[i].x, st.ground[2 * i],
        st.ground[2 * i + 1], h);
    st.forces[2 * i] = c.f_cx;
    st.forces[2 * i + 1] = c.f_cz;
    st.ground[2 * i] = c.x_g;
    st.modes[i] = c.mode;
  }
  // The acceleration at (q_mid, v_mid): semi_implicit_acceleration on the mid state.
  StepState mid = st;
  std::copy(q_mid, q_mid + 6, mid.q);
  std::copy(v_mid, v_mid + 6, mid.v);
  semi_implicit_acceleration(r, data, mid, levers, tau);
  std::copy(mid.a, mid.a + 6, st.a);
  std::copy(tau, tau + 3, st.tau);
  for (int i = 0; i < 6; ++i) st.v[i] = v0[i] + h * st.a[i];
  for (int i = 0; i < 6; ++i) st.q[i] = q_mid[i] + half * st.v[i];
  Lever end[2];
  contact_levers(r, st.q[2], end);
  const double z1 = st.q[1];
  for (int i = 0; i < 2; ++i) st.ground[2 * i + 1] = contact.surface_after(z_g[i], z1 + end[i].z, h);
  bookkeep(st, v0, h, levers);
}

void step(int integrator, const Robot& r, pinocchio::Data& data, const GroundContact& contact,
          StepState& st, const double tau[3], const double (*G)[6], double h) {
  if (integrator == kMidpoint) {
    midpoint_update(r, data, contact, st, tau, h);
    return;
  }
  Lever levers[2];
  contact_levers(r, st.q[2], levers);
  apply_ground_law(contact, st, levers, h);
  if (integrator == kLinearlyImplicitEuler) {
    linearly_implicit_update(r, data, contact, st, levers, tau, G, h);
  } else {
    semi_implicit_acceleration(r, data, st, levers, tau);
  }
  advance(st, h, levers);
}

void solve_linear(double A[6][6], double b[6]) {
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

void linearly_implicit_update(const Robot& r, pinocchio::Data& data,
                              const GroundContact& contact, StepState& st,
                              const Lever levers[2], const double tau[3],
                              const double (*G)[6], double dt) {
  const GroundParams& p = contact.params();
  const double K_n = p.normal_stiffness, D_n = p.normal_damping;
  const double c_t = p.tangential_stiffness * dt + p.tangential_damping;
  const double mu = p.friction_coefficient;
  double* f = st.forces;
  const Eigen::Map<const Eigen::VectorXd> qv(st.q, 6), vv(st.v, 6);
  pinocchio::crba(r.model, data, ConstRef(qv), pinocchio::Convention::LOCAL);
  data.M.triangularView<Eigen::StrictlyLower>() =
      data.M.transpose().triangularView<Eigen::StrictlyLower>();
  const Eigen::VectorXd& nle = pinocchio::nonLinearEffects(r.model, data, ConstRef(qv), ConstRef(vv));
  double M[6][6], h[6];
  for (int i = 0; i < 6; ++i) {
    h[i] = nle[i];
    for (int j = 0; j < 6; ++j) M[i][j] = data.M(i, j);
  }
  const double* vs = st.v;
  double f0[4];
  std::copy(f, f + 4, f0);
  bool active[2], slip[2];
  double rows[2][2][6];
  double Jv[2][2];
  for (int i = 0; i < 2; ++i) {
    active[i] = f0[2 * i + 1] > 0.0;
    slip[i] = st.modes[i] == kSlip;
    const double r_x = levers[i].x, r_z = levers[i].z;
    const double jx[6] = {1.0, 0.0, r_z, 0.0, 0.0, 0.0};
    const double jz[6] = {0.0, 1.0, -r_x, 0.0, 0.0, 0.0};
    std::copy(jx, jx + 6, rows[i][0]);
    std::copy(jz, jz + 6, rows[i][1]);
    Jv[i][0] = vs[0] + r_z * vs[2];
    Jv[i][1] = vs[1] - r_x * vs[2];
  }
  double dv[6] = {0.0};
  for (int iteration = 0; iteration < 4; ++iteration) {
    double A[6][6] = {};
    double b[6] = {0.0, 0.0, 0.0, tau[0], tau[1], tau[2]};
    if (G != nullptr) {
      for (int rr = 0; rr < 3; ++rr)
        for (int c = 0; c < 6; ++c) A[3 + rr][c] += G[rr][c];
    }
    for (int i = 0; i < 2; ++i) {
      if (!active[i]) continue;
      const double* Jx = rows[i][0];
      const double* Jz = rows[i][1];
      const double fx0 = f0[2 * i], fz0 = f0[2 * i + 1];
      const double k_z = -(K_n * dt + D_n);
      const double cz = -K_n * dt * Jv[i][1];
      for (int rr = 0; rr < 6; ++rr) {
        b[rr] += (fz0 + cz) * Jz[rr];
        for (int c = 0; c < 6; ++c) A[rr][c] += Jz[rr] * (k_z * Jz[c]);
      }
      if (slip[i]) {
        const double sign = fx0 > 0.0 ? 1.0 : -1.0;
        for (int rr = 0; rr < 6; ++rr) {
          b[rr] += sign * mu * (fz0 + cz) * Jx[rr];
          for (int c = 0; c < 6; ++c) A[rr][c] += sign * mu * (Jx[rr] * (k_z * Jz[c]));
        }
      } else {
        for (int rr = 0; rr < 6; ++rr) {
          b[rr] += fx0 * Jx[rr];
          for (int c = 0; c < 6; ++c) A[rr][c] -= c_t * (Jx[rr] * Jx[c]);
        }
      }
    }
    double system[6][6];
    for (int rr = 0; rr < 6; ++rr) {
      for (int c = 0; c < 6; ++c) system[rr][c] = M[rr][c] - dt * A[rr][c];
      dv[rr] = dt * (b[rr] - h[rr]);
    }
    solve_linear(system, dv);
    bool changed = false;
    for (int i = 0; i < 2; ++i) {
      if (!active[i]) {
        f[2 * i] = f[2 * i + 1] = 0.0;
        continue;
      }
      const double jz_dv = dv[1] - levers[i].x * dv[2];
      const double fz = f0[2 * i + 1] - K_n * dt * Jv[i][1] - (K_n * dt + D_n) * jz_dv;
      if (fz < 0.0) {
        active[i] = false;
        changed = true;
        continue;
      }
      double fx;
      if (slip[i]) {
        fx = (f0[2 * i] > 0.0 ? 1.0 : -1.0) * mu * fz;
      } else {
        fx = f0[2 * i] - c_t * (dv[0] + levers[i].z * dv[2]);
        if (std::abs(fx) > mu * fz) {
          slip[i] = true;
          f0[2 * i] = fx;
          changed = true;
          continue;
        }
      }
      f[2 * i] = fx;
      f[2 * i + 1] = fz;
    }
    if (!changed) break;
  }
  for (int i = 0; i < 2; ++i) {
    st.modes[i] = !active[i] ? kFree : (slip[i] ? kSlip : kStick);
    if (active[i]) {
      const double r_x = levers[i].x, r_z = levers[i].z;
      st.ground[2 * i + 1] += dt * ((vs[1] + dv[1]) - r_x * (vs[2] + dv[2]));
      if (!slip[i]) st.ground[2 * i] += dt * (dv[0] + r_z * dv[2]);
    }
  }
  for (int i = 0; i < 6; ++i) st.a[i] = dv[i] / dt;
  for (int rr = 0; rr < 3; ++rr) {
    double s = tau[rr];
    if (G != nullptr) {
      for (int c = 0; c < 6; ++c) s += G[rr][c] * dv[c];
    }
    st.tau[rr] = s;
  }
}

}  // namespace hopperpin
