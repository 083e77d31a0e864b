// The hopping controller of Section III: flight servo, stance virtual spring,
// phase logic.
//
// Python counterpart: hopperpin/control/hopping.py (HoppingController), the
// readable reference, where the law and every choice are documented. This is
// the same law, statement by statement in the same order, so that the two agree
// bit for bit; tests/test_engine.py checks it.
#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include <pinocchio/multibody/data.hpp>

#include "control/sensing.hpp"
#include "generated/seam.hpp"  // Phase, kReferenceStep
#include "robot/chain.hpp"
#include "world/terrain.hpp"
#include "robot/robot.hpp"

namespace hopperpin {

struct ControllerParams {
  double flight_kp, flight_kd;
  double compression_stiffness, decompression_stiffness;
  double leg_rest_length, spring_preload;
  double stance_kp, stance_kd;
  double desired_speed, foot_placement_gain, max_speed_error, foot_placement_integral_gain;
  double stance_duration_guess, apex_height, minimum_decompression_stiffness;
  bool height_control, flight_feedforward, zmp_control;
  double zmp_heel_target, zmp_toe_target, zmp_split, support_margin, touchdown_height;
  bool heights_from_foothold;
};

struct FlightPlan {
  double swing_fraction, retraction, min_swing_time, rearm_height, landing_match, landing_time;
};

// What a controller hands the engine after each call (logged, and read by the
// linearly implicit integrator).
struct ControlOutput {
  double tau[3] = {0.0, 0.0, 0.0};
  int phase = kFlight;
  double spring_force[2] = {0.0, 0.0};
  double spring_stiffness = 0.0;
  // d tau / d v of the last torques (the controller's velocity feedback).
  double torque_velocity_jacobian[3][6] = {};
  // The controller's event value at the state of the call (the switching
  // function of its phase's end), if it has events.
  bool has_event = false;
  double event_value = 0.0;
};

// Everything the hopping controller remembers between calls (the Python
// reference's attributes of the same names).
struct HoppingMemory {
  int phase = kFlight;
  int hops = 0;
  bool armed = false;
  double stance_duration = 0.0;
  double touchdown_time = 0.0;
  double touchdown_x = 0.0;
  double last_mean_speed = 0.0;
  double decompression_stiffness = 0.0;
  double placement_offset = 0.0;
  double stance_impulse = 0.0;
  double impulse_target = 0.0;
  double last_time = 0.0;
  // The flight plan, set at lift-off.
  double flight_start = 0.0;
  double angle0 = 0.0;
  double length0 = 0.0;
  double com0[2] = {0.0, 0.0};
  double com_velocity0[2] = {0.0, 0.0};
  double hip_offset[2] = {0.0, 0.0};
  double touchdown_eta = 0.0;
  double touchdown_hip[2] = {0.0, 0.0};
  double swing_time = 0.0;
  double foothold_z = 0.0;  // the last foothold's height (heights_from_foothold)
};

// The memory as a vector in the order of hopperpin.control.hopping.MEMORY_FIELDS.
inline std::vector<double> memory_vector(const HoppingMemory& m) {
  return {static_cast<double>(m.phase), static_cast<double>(m.hops), m.armed ? 1.0 : 0.0,
          m.stance_duration, m.touchdown_time, m.touchdown_x, m.last_mean_speed,
          m.decompression_stiffness, m.placement_offset, m.stance_impulse, m.impulse_target,
          m.last_time, m.flight_start, m.angle0, m.length0, m.com0[0], m.com0[1],
          m.com_velocity0[0], m.com_velocity0[1], m.hip_offset[0], m.hip_offset[1],
          m.touchdown_eta, m.touchdown_hip[0], m.touchdown_hip[1], m.swing_time,
          m.foothold_z};
}
constexpr std::size_t kMemoryFields = 26;

inline void set_memory_vector(HoppingMemory& m, const std::vector<double>& x) {
  if (x.size() != kMemoryFields) return;
  m.phase = static_cast<int>(x[0]);
  m.hops = static_cast<int>(x[1]);
  m.armed = x[2] != 0.0;
  m.stance_duration = x[3];
  m.touchdown_time = x[4];
  m.touchdown_x = x[5];
  m.last_mean_speed = x[6];
  m.decompression_stiffness = x[7];
  m.placement_offset = x[8];
  m.stance_impulse = x[9];
  m.impulse_target = x[10];
  m.last_time = x[11];
  m.flight_start = x[12];
  m.angle0 = x[13];
  m.length0 = x[14];
  m.com0[0] = x[15];
  m.com0[1] = x[16];
  m.com_velocity0[0] = x[17];
  m.com_velocity0[1] = x[18];
  m.hip_offset[0] = x[19];
  m.hip_offset[1] = x[20];
  m.touchdown_eta = x[21];
  m.touchdown_hip[0] = x[22];
  m.touchdown_hip[1] = x[23];
  m.swing_time = x[24];
  m.foothold_z = x[25];
}

class HoppingController {
 public:
  HoppingController(const Robot* robot, const ControllerParams& p, const FlightPlan& plan)
      : r_(robot), p_(p), plan_(plan) {}

  void reset(double t, const double* q, const double* v);
  // The torques at time t for state (q, v); `data` is a workspace for the
  // feedforward's CRBA and RNEA.
  void compute(double t, const double* q, const double* v, pinocchio::Data& data,
               ControlOutput& out);
  // The switching function of the phase's end at (q, v): > 0 while it holds.
  double event_value(const double* q, const double* v);

  HoppingMemory memory;
  ControllerParams& params() { return p_; }
  // The ground the foot switch senses (null: flat, z = 0).
  void set_terrain(const Terrain* terrain) { terrain_ = terrain; }
  // The hopper's chain at its last state, shared with the hop record (null: none).
  void set_chain_cache(ChainCache* cache) { chain_ = cache; }
  // New gains and plan from now on; the memory is kept.
  void set_params(const ControllerParams& p, const FlightPlan& plan) {
    p_ = p;
    plan_ = plan;
  }
  const ControllerParams& params() const { return p_; }
  const LegSensor& sensor() const { return s_; }

 private:
  void on_touchdown(double t, const double* q);
  void start_flight(double t, const double* q, const double* v);
  void predicted_hip(double t, double& x, double& z) const;
  double foot_placement(double xd) const;
  double clipped_placement(double xd) const;
  double touchdown_angle(double xd) const;
  void leg_reference(double t, double angle_td, double& dx, double& dz) const;
  void flight_torque(double t, const double* q, const double* v, pinocchio::Data& data,
                     ControlOutput& out);
  double thrust_stiffness(const double* q) const;
  void stance_torque(double t, const double* q, const double* v, ControlOutput& out);
  double current_event_value() const;

  const Robot* r_;
  const Terrain* terrain_ = nullptr;
  ChainCache* chain_ = nullptr;
  ControllerParams p_;
  FlightPlan plan_;
  LegSensor s_;
};

}  // namespace hopperpin
