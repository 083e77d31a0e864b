// The hopping controller's law (hopping.hpp); Python counterpart:
// hopperpin/control/hopping.py, statement by statement. Its memory's fields are named as
// the seam names them (HoppingMemory: com0_x, not com0[0]).
#include "control/hopping.hpp"

#include <algorithm>

#include <pinocchio/algorithm/crba.hpp>
#include <pinocchio/algorithm/rnea.hpp>

#include "robot/dynamics_terms.hpp"

namespace hopperpin {

namespace {

constexpr double kPi = 3.141592653589793;  // Python's math.pi

inline double length(double x, double z) { return std::sqrt(x * x + z * z); }

inline double min_jerk(double s) {
  if (s <= 0.0) return 0.0;
  if (s >= 1.0) return 1.0;
  const double s2 = s * s;
  return s2 * s * (10.0 - 15.0 * s + 6.0 * s2);
}

using ConstRef = Eigen::Ref<const Eigen::VectorXd>;

}  // namespace

void HoppingController::reset(double t, const double* q, const double* v) {
  HoppingMemory& m = memory_;
  m.phase = kFlight;
  m.stance_duration = p_.stance_duration_guess;
  m.touchdown_time = std::numeric_limits<double>::quiet_NaN();
  m.hops = 0;
  m.armed = false;
  m.decompression_stiffness = p_.decompression_stiffness;
  m.placement_offset = 0.0;
  m.stance_impulse = 0.0;
  m.impulse_target = std::numeric_limits<double>::infinity();
  m.last_time = t;
  m.touchdown_x = 0.0;
  m.last_mean_speed = std::numeric_limits<double>::quiet_NaN();
  m.foothold_z = 0.0;
  if (p_.heights_from_foothold) {
    // Until the first touchdown: the ground below the lower sole at the start.
    s_.update(*r_, q, v, terrain_, chain_);
    const int lower = s_.sole_heights[0] <= s_.sole_heights[1] ? 0 : 1;
    m.foothold_z = s_.sole_z[lower] - s_.sole_heights[lower];
  }
  start_flight(t, q, v);
}

void HoppingController::on_touchdown(double t, const double* q) {
  HoppingMemory& m = memory_;
  const double x_hip = q[0] + s_.leg[0];
  m.stance_impulse = 0.0;
  const double weight = r_->total_mass * r_->gravity;
  if (p_.heights_from_foothold) {
    m.foothold_z = s_.sole_z[s_.sole_heights[0] <= s_.sole_heights[1] ? 0 : 1];
  }
  if (m.hops == 0) {
    const double z_hip = q[1] + s_.leg[1] - m.foothold_z;
    const double v_td = s_.com_velocity[1];
    const double v_lo = std::sqrt(2.0 * r_->gravity * std::max(0.0, p_.apex_height - z_hip));
    m.impulse_target = r_->total_mass * (v_lo - v_td) + weight * p_.stance_duration_guess;
  } else {
    const double cycle_time = t - m.touchdown_time;
    m.impulse_target = weight * cycle_time;
    const double mean_speed = (x_hip - m.touchdown_x) / cycle_time;
    m.last_mean_speed = mean_speed;
    m.placement_offset += p_.foot_placement_integral_gain * (mean_speed - p_.desired_speed);
  }
  m.touchdown_time = t;
  m.touchdown_x = x_hip;
  m.hops += 1;
}

void HoppingController::start_flight(double t, const double* q, const double* v) {
  HoppingMemory& m = memory_;
  s_.update(*r_, q, v, terrain_, chain_);
  m.flight_start = t;
  m.angle0 = std::atan2(s_.leg[0], s_.leg[1]);
  m.length0 = length(s_.leg[0], s_.leg[1]);
  m.com0_x = s_.com[0];
  m.com0_z = s_.com[1];
  m.com_velocity0_x = s_.com_velocity[0];
  m.com_velocity0_z = s_.com_velocity[1];
  m.hip_offset_x = q[0] + s_.leg[0] - m.com0_x;
  m.hip_offset_z = q[1] + s_.leg[1] - m.com0_z;
  const double L0 = p_.leg_rest_length;
  const double x_f = clipped_placement(m.com_velocity0_x);
  double z_td = r_->sole_depth + std::sqrt(L0 * L0 - x_f * x_f) - m.hip_offset_z;
  z_td += m.foothold_z;
  const double zc = m.com0_z, zd = m.com_velocity0_z;
  const double g = r_->gravity;
  const double disc = zd * zd + 2.0 * g * (zc - z_td);
  const double t_flight = disc > 0.0 ? (zd + std::sqrt(disc)) / g : 0.0;
  m.touchdown_eta = t + t_flight;
  predicted_hip(m.touchdown_eta, m.touchdown_hip_x, m.touchdown_hip_z);
  m.swing_time = std::max(plan_.min_swing_time, plan_.swing_fraction * t_flight);
}

void HoppingController::predicted_hip(double t, double& x, double& z) const {
  const HoppingMemory& m = memory_;
  const double dt = t - m.flight_start;
  x = m.com0_x + m.hip_offset_x + m.com_velocity0_x * dt;
  z = m.com0_z + m.hip_offset_z + (m.com_velocity0_z - 0.5 * r_->gravity * dt) * dt;
}

double HoppingController::foot_placement(double xd) const {
  const double error =
      std::min(p_.max_speed_error, std::max(-p_.max_speed_error, xd - p_.desired_speed));
  return xd * memory_.stance_duration / 2.0 + p_.foot_placement_gain * error +
         memory_.placement_offset;
}

double HoppingController::clipped_placement(double xd) const {
  const double L0 = p_.leg_rest_length;
  return std::max(-0.8 * L0, std::min(0.8 * L0, foot_placement(xd)));
}

double HoppingController::touchdown_angle(double xd) const {
  const double L0 = p_.leg_rest_length;
  const double x_f = clipped_placement(xd);
  return std::atan2(-x_f, std::sqrt(L0 * L0 - x_f * x_f));
}

void HoppingController::leg_reference(double t, double angle_td, double& dx, double& dz) const {
  const HoppingMemory& m = memory_;
  const double L0 = p_.leg_rest_length;
  const double s = (t - m.flight_start) / m.swing_time;
  const double b = min_jerk(s);
  const double angle = m.angle0 + (angle_td - m.angle0) * b;
  double dip = 0.0;
  if (0.0 < s && s < 1.0) {
    const double bump = std::sin(kPi * s);
    dip = plan_.retraction * (bump * bump);
  }
  const double len = m.length0 + (L0 - m.length0) * b - dip;
  dx = len * std::sin(angle);
  dz = len * std::cos(angle);
  if (plan_.landing_match > 0.0 && plan_.landing_time > 0.0) {
    const double T = m.touchdown_eta;
    const double w = min_jerk((t - (T - plan_.landing_time)) / plan_.landing_time);
    if (w > 0.0) {
      double hx, hz;
      predicted_hip(t, hx, hz);
      const double Hx = m.touchdown_hip_x, Hz = m.touchdown_hip_z;
      const double k = plan_.landing_match * w;
      dx -= k * (Hx - hx);
      dz -= k * (Hz - hz);
    }
  }
}

void HoppingController::flight_torque(double t, const double* q, const double* v,
                                      pinocchio::Data& data, ControlOutput& out) {
  const double xd = s_.com_velocity[0];
  const double h = kReferenceStep;
  const double l1 = r_->shank_length, l2 = r_->thigh_length;
  const double angle_td = touchdown_angle(xd);
  double dx, dz, psi1, psi2, psi1b, psi2b, psi1c, psi2c;
  leg_reference(t, angle_td, dx, dz);
  leg_inverse_kinematics(dx, dz, l1, l2, psi1, psi2);
  leg_reference(t + h, angle_td, dx, dz);
  leg_inverse_kinematics(dx, dz, l1, l2, psi1b, psi2b);
  leg_reference(t + 2 * h, angle_td, dx, dz);
  leg_inverse_kinematics(dx, dz, l1, l2, psi1c, psi2c);
  const double dpsi1 = (4.0 * psi1b - 3.0 * psi1 - psi1c) / (2.0 * h);
  const double dpsi2 = (4.0 * psi2b - 3.0 * psi2 - psi2c) / (2.0 * h);
  const double pitch = q[2] + q[3] + q[4] + q[5];
  const double pitch_rate = v[2] + v[3] + v[4] + v[5];
  const double th_d[3] = {q[2] + q[3], psi2 - psi1, pitch - psi2};
  const double thd_d[3] = {v[2] + v[3], dpsi2 - dpsi1, pitch_rate - dpsi2};
  const double kp = p_.flight_kp, kd = p_.flight_kd;
  for (int i = 0; i < 3; ++i) {
    out.tau[i] = kp * (th_d[i] - q[3 + i]) + kd * (thd_d[i] - v[3 + i]);
  }
  if (p_.flight_feedforward) {
    const double ddpsi1 = (psi1 - 2.0 * psi1b + psi1c) / (h * h);
    const double ddpsi2 = (psi2 - 2.0 * psi2b + psi2c) / (h * h);
    const double a_j[3] = {ddpsi1, ddpsi2 - ddpsi1, -ddpsi2};
    const Eigen::Map<const Eigen::VectorXd> qv(q, 6), vv(v, 6);
    // Python's pin.crba returns the LOCAL-convention CRBA, symmetrised.
    pinocchio::crba(r_->model, data, ConstRef(qv), pinocchio::Convention::LOCAL);
    data.M.triangularView<Eigen::StrictlyLower>() =
        data.M.transpose().triangularView<Eigen::StrictlyLower>();
    const Eigen::VectorXd& nle = pinocchio::nonLinearEffects(r_->model, data, ConstRef(qv),
                                                             ConstRef(vv));
    double ff[3];
    flight_torques_from_terms(data.M, nle, a_j, ff);
    for (int i = 0; i < 3; ++i) out.tau[i] += ff[i];
  }
  auto& G = out.torque_velocity_jacobian;
  for (auto& row : G) std::fill(std::begin(row), std::end(row), 0.0);
  G[0][2] = kd;
  G[1][4] = -kd;
  G[2][2] = G[2][3] = G[2][4] = kd;
  out.spring_force[0] = out.spring_force[1] = 0.0;
  out.spring_stiffness = 0.0;
}

double HoppingController::thrust_stiffness(const double* q) const {
  if (!p_.height_control) return p_.decompression_stiffness;
  const double delta = p_.leg_rest_length - length(s_.leg[0], s_.leg[1]);
  if (delta <= 1e-6) return p_.decompression_stiffness;
  const double z_hip = q[1] + s_.leg[1] - memory_.foothold_z;
  const double lift =
      r_->total_mass * r_->gravity * (p_.apex_height - z_hip) - p_.spring_preload * delta;
  const double K = 2.0 * lift / (delta * delta);
  return std::min(std::max(K, p_.minimum_decompression_stiffness), p_.decompression_stiffness);
}

void HoppingController::stance_torque(double t, const double* q, const double* v,
                                      ControlOutput& out) {
  HoppingMemory& m = memory_;
  const double K_s = m.phase == kCompression ? p_.compression_stiffness : m.decompression_stiffness;
  const double L = length(s_.leg[0], s_.leg[1]);
  const double e_x = s_.leg[0] / L, e_z = s_.leg[1] / L;
  const double f = p_.spring_preload + K_s * std::max(0.0, p_.leg_rest_length - L);
  double f_x = f * e_x;
  const double f_z = f * e_z;
  const auto& J = s_.jacobian;
  m.stance_impulse += f_z * (t - m.last_time);
  const double th3_d = -q[2] - q[3] - q[4];
  const double th3d_d = -v[2] - v[3] - v[4];
  double tau3 = p_.stance_kp * (th3_d - q[5]) + p_.stance_kd * (th3d_d - v[5]);
  auto& G = out.torque_velocity_jacobian;
  for (auto& row : G) std::fill(std::begin(row), std::end(row), 0.0);
  if (!p_.zmp_control) {
    out.tau[0] = J[0][0] * f_x + J[1][0] * f_z;
    out.tau[1] = J[0][1] * f_x + J[1][1] * f_z;
    out.tau[2] = tau3;
    for (int col = 2; col < 6; ++col) G[2][col] = -p_.stance_kd;
  } else {
    const double share = std::min(1.0, m.stance_impulse / m.impulse_target);
    const double x_t = p_.zmp_heel_target + (p_.zmp_toe_target - p_.zmp_heel_target) * share;
    const double w = p_.zmp_split;
    const double heel = r_->contact_points[0].x, toe = r_->contact_points[1].x;
    const double lo = heel + p_.support_margin - x_t;
    const double hi = toe - p_.support_margin - x_t;
    double upper = std::numeric_limits<double>::infinity();
    double lower = -std::numeric_limits<double>::infinity();
    if (w > 0.0) {
      upper = std::min(upper, hi * f_z / w);
      lower = std::max(lower, lo * f_z / w);
    }
    if (w < 1.0) {
      upper = std::min(upper, -lo * f_z / (1.0 - w));
      lower = std::max(lower, -hi * f_z / (1.0 - w));
    }
    upper = std::max(upper, 0.0);
    lower = std::min(lower, 0.0);
    const bool bounded = !(lower <= tau3 && tau3 <= upper);
    tau3 = std::min(std::max(tau3, lower), upper);
    const double z_hip = q[1] + s_.leg[1] - memory_.foothold_z;
    const double offset = x_t + (f_z > 0.0 ? w * tau3 / f_z : 0.0);
    const double F_x = f_z * (s_.leg[0] - offset) / z_hip;
    out.tau[0] = J[0][0] * F_x + J[1][0] * f_z + tau3;
    out.tau[1] = J[0][1] * F_x + J[1][1] * f_z + tau3;
    out.tau[2] = tau3;
    f_x = F_x;
    if (!bounded) {
      const double k = -p_.stance_kd;
      const double w0 = 1.0 - w * J[0][0] / z_hip;
      const double w1 = 1.0 - w * J[0][1] / z_hip;
      for (int col = 2; col < 6; ++col) {
        G[0][col] = w0 * k;
        G[1][col] = w1 * k;
        G[2][col] = k;
      }
    }
  }
  out.spring_force[0] = f_x;
  out.spring_force[1] = f_z;
  out.spring_stiffness = K_s;
}

double HoppingController::current_event_value() const {
  const double lowest = std::min(s_.sole_heights[0], s_.sole_heights[1]);
  if (memory_.phase == kFlight) {
    return memory_.armed ? lowest - p_.touchdown_height : std::numeric_limits<double>::infinity();
  }
  if (memory_.phase == kCompression) return -s_.hip_velocity[1];
  return std::min(p_.leg_rest_length - length(s_.leg[0], s_.leg[1]), p_.touchdown_height - lowest);
}

double HoppingController::event_value(const double* q, const double* v) {
  s_.update(*r_, q, v, terrain_, chain_);
  return current_event_value();
}

void HoppingController::compute(double t, const double* q, const double* v,
                                pinocchio::Data& data, ControlOutput& out) {
  HoppingMemory& m = memory_;
  s_.update(*r_, q, v, terrain_, chain_);
  if (m.phase == kFlight) {
    if (!m.armed && std::min(s_.sole_heights[0], s_.sole_heights[1]) > plan_.rearm_height) {
      m.armed = true;
    }
    if (current_event_value() <= 0.0) {
      m.phase = kCompression;
      on_touchdown(t, q);
    }
  } else if (m.phase == kCompression) {
    if (current_event_value() <= 0.0) {
      m.phase = kDecompression;
      m.decompression_stiffness = thrust_stiffness(q);
    }
  } else if (current_event_value() <= 0.0) {
    m.phase = kFlight;
    m.stance_duration = t - m.touchdown_time;
    m.armed = false;
    start_flight(t, q, v);
  }
  if (m.phase == kFlight) {
    flight_torque(t, q, v, data, out);
  } else {
    stance_torque(t, q, v, out);
  }
  m.last_time = t;
  out.phase = m.phase;
}

}  // namespace hopperpin
