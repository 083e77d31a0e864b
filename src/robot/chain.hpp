// The leg's closed-form kinematics, eqs. (6)-(9).
//
// Python counterpart: hopperpin/robot/chain.py. Same expressions in the same order, so that the two
// agree bit for bit (the build disables floating-point contraction).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstring>

#include "robot/robot.hpp"

namespace hopperpin {

// R_y(psi) (a, c) of eq. (9), from the angle's cosine and sine.
inline Point2 rotate(const Point2& p, double cos_psi, double sin_psi) {
  return {p.x * cos_psi + p.z * sin_psi, -p.x * sin_psi + p.z * cos_psi};
}

// The chain at one state: hopperpin.robot.chain.Chain.evaluate, the
// same expressions; the centre of mass only if asked for.
struct ChainState {
  Point2 knee, hip_offset, leg, hip_velocity;
  Point2 soles[2];
  double psi1d = 0.0, psi2d = 0.0;
  Point2 com, com_velocity;
  Point2 body_centre;  // the body's centre of mass, from the ankle (with the com)
};

inline ChainState evaluate_chain(const Robot& r, const double* q, const double* v, bool with_com) {
  ChainState s;
  const double x = q[0], z = q[1], beta = q[2], th1 = q[3], th2 = q[4], th3 = q[5];
  const double xd = v[0], zd = v[1], betad = v[2], th1d = v[3], th2d = v[4], th3d = v[5];
  const double psi1 = beta + th1;
  const double psi2 = psi1 + th2;
  const double cb = std::cos(beta), sb = std::sin(beta);
  const double c1 = std::cos(psi1), s1 = std::sin(psi1);
  const double c2 = std::cos(psi2), s2 = std::sin(psi2);
  const Point2 k = rotate(r.knee_offset, c1, s1);
  const Point2 h = rotate(r.hip_offset, c2, s2);
  const double leg_x = k.x + h.x, leg_z = k.z + h.z;
  const double psi1d = betad + th1d;
  const double psi2d = psi1d + th2d;
  s.knee = k;
  s.hip_offset = h;
  s.leg = {leg_x, leg_z};
  s.psi1d = psi1d;
  s.psi2d = psi2d;
  s.hip_velocity = {xd + psi1d * k.z + psi2d * h.z, zd - psi1d * k.x - psi2d * h.x};
  s.soles[0] = rotate(r.contact_points[0], cb, sb);
  s.soles[1] = rotate(r.contact_points[1], cb, sb);
  if (!with_com) return s;
  const double psi3 = psi2 + th3;
  const double c3 = std::cos(psi3), s3 = std::sin(psi3);
  const double psi3d = psi2d + th3d;
  const double m0 = r.link_mass[0], m1 = r.link_mass[1], m2 = r.link_mass[2],
               m3 = r.link_mass[3];
  const Point2 r0 = rotate(r.link_com[0], cb, sb);
  const Point2 r1 = rotate(r.link_com[1], c1, s1);
  const Point2 g2 = rotate(r.link_com[2], c2, s2);
  const Point2 g3 = rotate(r.link_com[3], c3, s3);
  const double r2x = k.x + g2.x, r2z = k.z + g2.z;
  const double r3x = leg_x + g3.x, r3z = leg_z + g3.z;
  s.body_centre = {r3x, r3z};
  const double px = m0 * r0.x + m1 * r1.x + m2 * r2x + m3 * r3x;
  const double pz = m0 * r0.z + m1 * r1.z + m2 * r2z + m3 * r3z;
  const double v0x = betad * r0.z, v0z = -betad * r0.x;
  const double v1x = psi1d * r1.z, v1z = -psi1d * r1.x;
  const double v2x = psi1d * k.z + psi2d * g2.z, v2z = -psi1d * k.x - psi2d * g2.x;
  const double v3x = psi1d * k.z + psi2d * h.z + psi3d * g3.z;
  const double v3z = -psi1d * k.x - psi2d * h.x - psi3d * g3.x;
  const double M = r.total_mass;
  s.com = {x + px / M, z + pz / M};
  s.com_velocity = {xd + (m0 * v0x + m1 * v1x + m2 * v2x + m3 * v3x) / M,
                    zd + (m0 * v0z + m1 * v1z + m2 * v2z + m3 * v3z) / M};
  return s;
}

// The chain at the last state it was asked for, kept for the next asker at that state
// (the controller's sensor, the hop record and the fall check all read the state at a
// step's end): the same values, computed once. Bit for bit: -0.0 is not 0.0 here.
struct ChainCache {
  const ChainState& at(const Robot& r, const double* q, const double* v) {
    if (!valid_ || std::memcmp(q, q_, sizeof q_) != 0 || std::memcmp(v, v_, sizeof v_) != 0) {
      std::copy(q, q + 6, q_);
      std::copy(v, v + 6, v_);
      s_ = evaluate_chain(r, q, v, true);
      valid_ = true;
    }
    return s_;
  }

 private:
  double q_[6] = {0.0}, v_[6] = {0.0};
  ChainState s_;
  bool valid_ = false;
};

// hopperpin.robot.chain.hip_acceleration.
inline Point2 hip_acceleration(const ChainState& s, const double* a) {
  const double psi1d = s.psi1d, psi2d = s.psi2d;
  const double psi1dd = a[2] + a[3];
  const double psi2dd = psi1dd + a[4];
  const Point2 k = s.knee, h = s.hip_offset;
  return {a[0] + psi1dd * k.z - psi1d * psi1d * k.x + psi2dd * h.z - psi2d * psi2d * h.x,
          a[1] - psi1dd * k.x - psi1d * psi1d * k.z - psi2dd * h.x - psi2d * psi2d * h.z};
}

}  // namespace hopperpin
