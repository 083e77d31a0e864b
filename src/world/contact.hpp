// The paper's soft ground contact at one foot point, eqs. (1)-(5).
//
// Python counterpart: hopperpin/world/contact.py (GroundContact), the readable
// reference; the discrete laws and their reasons are documented there. Same
// expressions in the same order.
#pragma once

#include <cmath>

#include "generated/seam.hpp"  // ContactMode

namespace hopperpin {

struct GroundParams {
  double normal_stiffness = 0.0;      // K_n [N/m]
  double normal_damping = 0.0;        // D_n [N s/m]
  double tangential_stiffness = 0.0;  // K_t [N/m]
  double tangential_damping = 0.0;    // D_t [N s/m]
  double friction_coefficient = 0.0;  // mu
};

struct ContactResult {
  double f_cx, f_cz, x_g, z_g;
  int mode;
};

struct Relaxation {
  double z, x;
};

class GroundContact {
 public:
  GroundContact() = default;
  GroundContact(const GroundParams& p, double dt)
      : p_(p), dt_(dt), half_(0.5 * dt), at_dt_(compute(dt)), at_half_(compute(0.5 * dt)) {}

  const GroundParams& params() const { return p_; }
  double dt() const { return dt_; }

  Relaxation relaxation(double h) const {
    if (h == dt_) return at_dt_;
    if (h == half_) return at_half_;
    return compute(h);
  }

  // One step of length h from the point's state at the step's start.
  ContactResult evaluate(double z_H, double xd_H, double zd_H, double x_g, double z_g,
                         double h) const {
    const double K_n = p_.normal_stiffness, D_n = p_.normal_damping;
    const Relaxation r = relaxation(h);
    const double z_free = z_g * r.z;
    double f_cz;
    if (z_H <= z_free) {
      z_g = z_H;
      f_cz = -K_n * z_g - D_n * zd_H;
      if (f_cz < 0.0) f_cz = 0.0;
    } else {
      z_g = z_free;
      f_cz = 0.0;
    }
    ContactResult c = tangential(f_cz, xd_H, x_g, h, h, r.x);
    c.z_g = z_g;
    return c;
  }

  // One step of length h from the point's state at mid-step; z_g of the result
  // is left as given (surface_after sets it from the end height).
  ContactResult evaluate_midpoint(double z_H, double xd_H, double zd_H, double x_g, double z_g,
                                  double h) const {
    const double K_n = p_.normal_stiffness, D_n = p_.normal_damping;
    const double half = 0.5 * h;
    double f_cz = 0.0;
    if (z_H <= z_g * relaxation(half).z) {
      f_cz = -K_n * z_H - D_n * zd_H;
      if (f_cz < 0.0) f_cz = 0.0;
    }
    ContactResult c = tangential(f_cz, xd_H, x_g, half, h, relaxation(h).x);
    c.z_g = z_g;
    return c;
  }

  double surface_after(double z_g, double z_H, double h) const {
    const double z_free = z_g * relaxation(h).z;
    return z_H <= z_free ? z_H : z_free;
  }

 private:
  Relaxation compute(double h) const {
    return {std::exp(-h * p_.normal_stiffness / p_.normal_damping),
            std::exp(-h * p_.tangential_stiffness / p_.tangential_damping)};
  }

  ContactResult tangential(double f_cz, double xd_H, double x_g, double h_force, double h,
                           double relax_x) const {
    const double K_t = p_.tangential_stiffness, D_t = p_.tangential_damping;
    const double bound = p_.friction_coefficient * f_cz;
    const double f_stick = -K_t * (x_g + h_force * xd_H) - D_t * xd_H;
    if (f_cz > 0.0 && -bound <= f_stick && f_stick <= bound) {
      return {f_stick, f_cz, x_g + h * xd_H, 0.0, kStick};
    }
    const double f_cx = f_stick > 0.0 ? bound : -bound;
    const double x_rest = -f_cx / K_t;
    return {f_cx, f_cz, x_rest + (x_g - x_rest) * relax_x, 0.0, f_cz > 0.0 ? kSlip : kFree};
  }

  GroundParams p_;
  double dt_ = 0.0;
  double half_ = 0.0;
  Relaxation at_dt_{1.0, 1.0};
  Relaxation at_half_{1.0, 1.0};
};

}  // namespace hopperpin
