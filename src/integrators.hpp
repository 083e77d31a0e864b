// The time-stepping schemes: one physics step of the hopper on the soft ground.
//
// Python counterpart: hopperpin/integrators.py, the readable reference, where
// both schemes are documented. Same operations in the same order.
#pragma once

#include <cmath>

#include <pinocchio/multibody/data.hpp>

#include "contact.hpp"
#include "hopping.hpp"
#include "robot.hpp"

namespace hopperpin {

// In the order of hopperpin.params.INTEGRATORS.
enum Integrator : int { kSemiImplicitEuler = 0, kLinearlyImplicitEuler = 1, kMidpoint = 2 };

struct StepState {
  double q[6] = {0.0}, v[6] = {0.0}, a[6] = {0.0};
  double tau[3] = {0.0};  // applied over the last step
  double forces[4] = {0.0}, ground[4] = {0.0};
  int modes[2] = {0, 0};
  double impulse[4] = {0.0};
  double work_actuator = 0.0, work_contact = 0.0;
};

struct Lever {
  double x, z;
};

inline void contact_levers(const Robot& r, double beta, Lever levers[2]) {
  const double c = std::cos(beta), s = std::sin(beta);
  for (int i = 0; i < 2; ++i) {
    const double d_i = r.contact_points[i].x, s_i = r.contact_points[i].z;
    levers[i] = {d_i * c + s_i * s, -d_i * s + s_i * c};
  }
}

inline void apply_ground_law(const GroundContact& contact, StepState& st, const Lever levers[2],
                             double h) {
  const double z = st.q[1], xd = st.v[0], zd = st.v[1], betad = st.v[2];
  for (int i = 0; i < 2; ++i) {
    const ContactResult c = contact.evaluate(z + levers[i].z, xd + betad * levers[i].z,
                                             zd - betad * levers[i].x, st.ground[2 * i],
                                             st.ground[2 * i + 1], h);
    st.forces[2 * i] = c.f_cx;
    st.forces[2 * i + 1] = c.f_cz;
    st.ground[2 * i] = c.x_g;
    st.ground[2 * i + 1] = c.z_g;
    st.modes[i] = c.mode;
  }
}

// a = ABA(q, v, tau + sum J^T f), eq. (20) with eq. (18); sets st.a and st.tau.
void semi_implicit_acceleration(const Robot& r, pinocchio::Data& data, StepState& st,
                                const Lever levers[2], const double tau[3]);

// Linearised backward Euler in the stiff terms; sets st.a, st.tau, and the
// forces, modes and ground of the pressing points. G = d tau / d v, or null.
void linearly_implicit_update(const Robot& r, pinocchio::Data& data,
                              const GroundContact& contact, StepState& st,
                              const Lever levers[2], const double tau[3],
                              const double (*G)[6], double dt);

// v += dt a, q += dt v, and the impulse and work of the step.
void advance(StepState& st, double dt, const Lever levers[2]);

// The impulse and work of a step from velocity v0 to st.v.
void bookkeep(StepState& st, const double v0[6], double dt, const Lever levers[2]);

// The midpoint step over h (forces and acceleration at mid-step).
void midpoint_update(const Robot& r, pinocchio::Data& data, const GroundContact& contact,
                     StepState& st, const double tau[3], double h);

// One step of length h of the given scheme, in place, with the torques held.
void step(int integrator, const Robot& r, pinocchio::Data& data, const GroundContact& contact,
          StepState& st, const double tau[3], const double (*G)[6], double h);

// x with A x = b by Gaussian elimination with partial pivoting (A, b modified;
// the solution is left in b).
void solve_linear(double A[6][6], double b[6]);

}  // namespace hopperpin
