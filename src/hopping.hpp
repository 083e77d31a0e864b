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

#include <pinocchio/multibody/data.hpp>

#include "kinematics.hpp"
#include "robot.hpp"

namespace hopperpin {

enum Phase : int { kFlight = 0, kCompression = 1, kDecompression = 2 };

struct ControllerParams {
  double flight_kp, flight_kd;
  double compression_stiffness, decompression_stiffness;
  double leg_rest_length, spring_preload;
  double stance_kp, stance_kd;
  double desired_speed, foot_placement_gain, max_speed_error, foot_placement_integral_gain;
  double stance_duration_guess, apex_height, minimum_decompression_stiffness;
  bool height_control, flight_feedforward, zmp_control;
  double zmp_heel_target, zmp_toe_target, zmp_split, support_margin, touchdown_height;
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
};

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
  ControllerParams p_;
  FlightPlan plan_;
  LegSensor s_;
};

}  // namespace hopperpin
