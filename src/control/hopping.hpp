// The hopping controller of Section III: flight servo, stance virtual spring,
// phase logic.
//
// Python counterpart: hopperpin/control/hopping.py (HoppingController), the
// readable reference, where the law and every choice are documented. This is
// the same law, statement by statement in the same order, so that the two agree
// bit for bit; tests/test_engine.py checks it. A compiled controller of the registry
// (control/registry.hpp): its memory is the seam's "hopping" fields (hopperpin/seam.py),
// its phases the seam's Phase codes.
#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include <pinocchio/multibody/data.hpp>

#include "control/memory.hpp"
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

// Everything the hopping controller remembers between calls: the fields of the seam's
// "hopping" memory (hopperpin/seam.py), the Python reference's attributes of the same
// names.
struct HoppingMemory {
  HOPPERPIN_MEMORY_STRUCT(HOPPERPIN_MEMORY_HOPPING)
};

// The gains, read by name (the fields of hopperpin.params.ControllerParams and FlightPlan).
template <class Reader>
ControllerParams read_controller_params(Reader& f) {
  ControllerParams p;
  p.flight_kp = f.num("flight_kp");
  p.flight_kd = f.num("flight_kd");
  p.compression_stiffness = f.num("compression_stiffness");
  p.decompression_stiffness = f.num("decompression_stiffness");
  p.leg_rest_length = f.num("leg_rest_length");
  p.spring_preload = f.num("spring_preload");
  p.stance_kp = f.num("stance_kp");
  p.stance_kd = f.num("stance_kd");
  p.desired_speed = f.num("desired_speed");
  p.foot_placement_gain = f.num("foot_placement_gain");
  p.max_speed_error = f.num("max_speed_error");
  p.foot_placement_integral_gain = f.num("foot_placement_integral_gain");
  p.stance_duration_guess = f.num("stance_duration_guess");
  p.apex_height = f.num("apex_height");
  p.minimum_decompression_stiffness = f.num("minimum_decompression_stiffness");
  p.height_control = f.flag("height_control");
  p.flight_feedforward = f.flag("flight_feedforward");
  p.zmp_control = f.flag("zmp_control");
  p.zmp_heel_target = f.num("zmp_heel_target");
  p.zmp_toe_target = f.num("zmp_toe_target");
  p.zmp_split = f.num("zmp_split");
  p.support_margin = f.num("support_margin");
  p.touchdown_height = f.num("touchdown_height");
  p.heights_from_foothold = f.flag("heights_from_foothold");
  f.done();
  return p;
}

template <class Reader>
FlightPlan read_flight_plan(Reader& f) {
  FlightPlan p;
  p.swing_fraction = f.num("swing_fraction");
  p.retraction = f.num("retraction");
  p.min_swing_time = f.num("min_swing_time");
  p.rearm_height = f.num("rearm_height");
  p.landing_match = f.num("landing_match");
  p.landing_time = f.num("landing_time");
  f.done();
  return p;
}

// A compiled controller (src/control/registry.hpp lists the members every one has).
class HoppingController {
 public:
  using Memory = HoppingMemory;

  HoppingController(const Robot* robot, const ControllerParams& p, const FlightPlan& plan)
      : r_(robot), p_(p), plan_(plan) {}
  // From {"params": ControllerParams' fields, "plan": FlightPlan's}.
  template <class Reader>
  static HoppingController from_params(const Robot* robot, Reader& f) {
    auto params = f.table("params");
    auto plan = f.table("plan");
    return HoppingController(robot, read_controller_params(params), read_flight_plan(plan));
  }

  // The ground the foot switch senses (null: flat, z = 0), and the hopper's chain at its
  // last state, shared with the hop record (null: none).
  void attach(const Terrain* terrain, ChainCache* chain) {
    terrain_ = terrain;
    chain_ = chain;
  }
  void reset(double t, const double* q, const double* v);
  // The torques at time t for state (q, v); `data` is a workspace for the
  // feedforward's CRBA and RNEA.
  void compute(double t, const double* q, const double* v, pinocchio::Data& data,
               ControlOutput& out);
  bool has_event() const { return true; }
  // The switching function of the phase's end at (q, v): > 0 while it holds.
  double event_value(const double* q, const double* v);
  std::vector<double> memory() const { return memory_vector(memory_); }
  void set_memory(const std::vector<double>& values) {
    set_memory_vector(memory_, values, "HoppingController");
  }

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
  HoppingMemory memory_;
};

}  // namespace hopperpin
