#include "engine/engine.hpp"

#include <algorithm>
#include <cmath>
#include <thread>

namespace hopperpin {

namespace {

template <class... Ts>
struct Overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
Overloaded(Ts...) -> Overloaded<Ts...>;

bool all_finite(const double* x, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(x[i])) return false;
  }
  return true;
}

}  // namespace

Hopper::Hopper(const Robot* r, const GroundParams& ground, std::shared_ptr<const Terrain> shape,
               std::vector<PushSpec> push_list, Controller c, const Settings& s)
    : robot(r),
      contact(ground, s.dt),
      terrain(std::move(shape)),
      push_specs(std::move(push_list)),
      pushes(push_specs),
      controller(std::move(c)),
      settings(s),
      chain(std::make_unique<ChainCache>()) {
  if (auto* hc = std::get_if<HoppingController>(&controller)) hc->set_chain_cache(chain.get());
}

void Hopper::reset(const double q0[6], const double v0[6], double start, pinocchio::Data& data) {
  state = StepState{};
  std::copy(q0, q0 + 6, state.q);
  std::copy(v0, v0 + 6, state.v);
  start_afresh(start);
  control = ControlOutput{};
  std::visit(Overloaded{
                 [&](HoppingController& c) { c.reset(t, state.q, state.v); },
                 [&](JointHold& c) { c.reset(state.q); },
                 [&](HeldTorque&) {},
                 [&](CallbackController& c) { c.reset(t, state.q, state.v); },
             },
             controller);
  call_controller(data, t, state);
  std::copy(control.tau, control.tau + 3, state.tau);
  observe(nullptr, nullptr);
}

void Hopper::start_afresh(double start) {
  t0 = start;
  t = start;
  step_index = 0;
  stop = StopInfo{};
  recorded = 0;
  last_recorded_step_ = -1;
  events.clear();
  error = nullptr;
  events_located = 0;
  hops = HopRecorder(robot, kLoadFraction);
  apexes.clear();
  pushes = PushSchedule(push_specs);
}

std::vector<double> Hopper::memory() const {
  return std::visit(Overloaded{
                        [](const HoppingController& c) { return memory_vector(c.memory); },
                        [](const JointHold& c) {
                          return std::vector<double>(c.angles, c.angles + 3);
                        },
                        [](const auto&) { return std::vector<double>(); },
                    },
                    controller);
}

void Hopper::restore_memory(const std::vector<double>& m) {
  std::visit(Overloaded{
                 [&](HoppingController& c) { set_memory_vector(c.memory, m); },
                 [&](JointHold& c) {
                   if (m.size() == 3) std::copy(m.begin(), m.end(), c.angles);
                 },
                 [](auto&) {},
             },
             controller);
}

void Hopper::set_state(const SavedState& saved, pinocchio::Data& data) {
  state = StepState{};
  std::copy(saved.q, saved.q + 6, state.q);
  std::copy(saved.v, saved.v + 6, state.v);
  std::copy(saved.a, saved.a + 6, state.a);
  std::copy(saved.ground, saved.ground + 4, state.ground);
  start_afresh(saved.t);
  restore_memory(saved.memory);
  call_controller(data, t, state);
  std::copy(control.tau, control.tau + 3, state.tau);
  observe(nullptr, nullptr);
}

bool Hopper::observe(const double* prev_t, const StepState* prev) {
  const double theta = hops.observe(t, state.q, state.v, state.a, state.tau, state.forces,
                                    control.phase, chain->at(*robot, state.q, state.v));
  if (std::isnan(theta) || prev == nullptr) return false;
  SavedState apex;
  const double t_prev = *prev_t;
  apex.t = t_prev + theta * (t - t_prev);
  for (int i = 0; i < 6; ++i) {
    apex.q[i] = prev->q[i] + theta * (state.q[i] - prev->q[i]);
    apex.v[i] = prev->v[i] + theta * (state.v[i] - prev->v[i]);
    apex.a[i] = state.a[i];
  }
  for (int i = 0; i < 4; ++i) {
    apex.ground[i] = prev->ground[i] + theta * (state.ground[i] - prev->ground[i]);
  }
  apex.memory = memory();
  apexes.push_back(apex);
  if (stop_at_apexes > 0 && static_cast<long>(apexes.size()) >= stop_at_apexes) {
    set_stop(kCompleted, kApex, {static_cast<double>(apexes.size()), apex.t});
    return true;
  }
  return false;
}

void Hopper::call_controller(pinocchio::Data& data, double at, const StepState& st) {
  std::visit(Overloaded{
                 [&](HoppingController& c) {
                   c.compute(at, st.q, st.v, data, control);
                   control.has_event = true;
                   control.event_value = c.event_value(st.q, st.v);
                 },
                 [&](JointHold& c) { c.compute(st.q, st.v, control); },
                 [&](HeldTorque& c) { c.compute(control); },
                 [&](CallbackController& c) {
                   c.compute(at, st.q, st.v, control);
                   control.has_event = static_cast<bool>(c.event_value);
                   if (control.has_event) control.event_value = c.event_value(st.q, st.v);
                 },
             },
             controller);
  event_start_ = control.event_value;
  pushes.observe_phase(at, control.phase);
}

double Hopper::event_value(const StepState& st) {
  return std::visit(Overloaded{
                        [&](HoppingController& c) { return c.event_value(st.q, st.v); },
                        [&](CallbackController& c) { return c.event_value(st.q, st.v); },
                        [&](auto&) { return 1.0; },
                    },
                    controller);
}

StepState Hopper::advanced(const StepState& from, double t_from, double h,
                           pinocchio::Data& data) const {
  StepState next = from;
  const World world{&contact, terrain.get(), &pushes};
  hopperpin::step(settings.integrator, *robot, data, world, next, control.tau,
                  control.torque_velocity_jacobian, t_from, h);
  return next;
}

StepState Hopper::split_at_event(double g_start, double g_end, const StepState& full,
                                 pinocchio::Data& data) {
  const double dt = settings.dt;
  double lo = 0.0, hi = 1.0, g_lo = g_start, g_hi = g_end;
  StepState at_hi = full;
  int side = 0;
  for (long it = 0; it < kEventIterations; ++it) {
    double theta = (lo * g_hi - hi * g_lo) / (g_hi - g_lo);
    if (!(lo < theta && theta < hi)) theta = 0.5 * (lo + hi);
    StepState trial = advanced(state, t, theta * dt, data);
    const double g = event_value(trial);
    if (g <= 0.0) {
      hi = theta;
      g_hi = g;
      at_hi = trial;
      if (side == -1) g_lo *= 0.5;
      side = -1;
    } else {
      lo = theta;
      g_lo = g;
      if (side == 1) g_hi *= 0.5;
      side = 1;
    }
    if (hi - lo <= kEventTolerance) break;
  }
  call_controller(data, t + hi * dt, at_hi);
  events_located += 1;
  const double t_event = t + hi * dt;
  StepState end = at_hi;
  if (hi < 1.0) {
    // The forces that acted over the step: their mean over its two sub-steps (reference.py).
    const double h1 = hi * dt, h2 = (1.0 - hi) * dt;
    end = advanced(at_hi, t_event, h2, data);
    for (int k = 0; k < 4; ++k) end.forces[k] = (h1 * at_hi.forces[k] + h2 * end.forces[k]) / dt;
    for (int k = 0; k < 2; ++k) {
      end.push_force[k] = (h1 * at_hi.push_force[k] + h2 * end.push_force[k]) / dt;
    }
  }
  event_start_ = event_value(end);
  return end;
}

bool Hopper::step(pinocchio::Data& data) {
  const Settings& s = settings;
  if (step_index % s.control_decimation == 0) call_controller(data, t, state);
  StepState next = advanced(state, t, s.dt, data);
  if (control.has_event && event_start_ > 0.0) {
    const double g_end = event_value(next);
    if (g_end <= 0.0) {
      next = split_at_event(event_start_, g_end, next, data);
    } else {
      event_start_ = g_end;
    }
  }
  // Everything a sample records must be finite; otherwise the state stays the
  // last finite one and the cause is reported.
  const bool finite = all_finite(next.q, 6) && all_finite(next.v, 6) && all_finite(next.a, 6) &&
                      all_finite(next.tau, 3) && all_finite(next.forces, 4) &&
                      all_finite(next.ground, 4) && all_finite(next.impulse, 4) &&
                      all_finite(next.push_impulse, 2) &&
                      std::isfinite(next.work_actuator + next.work_contact + next.work_push) &&
                      all_finite(control.spring_force, 2) &&
                      std::isfinite(control.spring_stiffness);
  if (!finite) {
    const double* f = next.forces;
    if (!all_finite(control.tau, 3)) {
      set_stop(kDiverged, kNonFiniteTorque, {control.tau[0], control.tau[1], control.tau[2]});
    } else if (!all_finite(next.forces, 4)) {
      set_stop(kDiverged, kNonFiniteForce, {f[0], f[1], f[2], f[3]});
    } else if (!all_finite(next.a, 6)) {
      const double* a = next.a;
      set_stop(kDiverged, kNonFiniteAcceleration, {a[0], a[1], a[2], a[3], a[4], a[5]});
    } else {
      set_stop(kDiverged, kOverflow, {});
    }
    return false;
  }
  state = next;
  step_index += 1;
  t = t0 + static_cast<double>(step_index) * s.dt;
  return true;
}

void Hopper::set_stop(int status, int cause, std::initializer_list<double> values) {
  stop.status = status;
  stop.cause = cause;
  stop.step = step_index;
  stop.t = t;
  std::fill(std::begin(stop.values), std::end(stop.values), 0.0);
  std::copy(values.begin(), values.end(), stop.values);
}

double Hopper::hip_height() {
  // z + the leg's vertical extent, above the ground beneath the hip (reference.py).
  const ChainState& s = chain->at(*robot, state.q, state.v);
  return state.q[1] + s.leg.z - terrain->height(state.q[0] + s.leg.x);
}

double Hopper::body_tilt() const {
  return std::abs(state.q[2] + state.q[3] + state.q[4] + state.q[5]);
}

bool Hopper::check_after_step() {
  const Settings& s = settings;
  double speed = 0.0;
  for (double x : state.v) speed = std::max(speed, std::abs(x));
  if (speed > kBlowupSpeed) {
    set_stop(kDiverged, kBlowUp, {speed});
    return true;
  }
  if (state.work_contact > kEnergySlack) {
    const GroundParams& p = contact.params();
    const double* g = state.ground;
    const double stored = 0.5 * (p.tangential_stiffness * (g[0] * g[0] + g[2] * g[2]) +
                                 p.normal_stiffness * (g[1] * g[1] + g[3] * g[3]));
    if (state.work_contact > stored + kEnergySlack) {
      set_stop(kDiverged, kEnergy, {state.work_contact, stored});
      return true;
    }
  }
  const double hip_z = hip_height();
  const double tilt = body_tilt();
  if (hip_z < s.fall_hip_height || tilt > s.fall_body_tilt) {
    set_stop(kFell, kFall, {hip_z, tilt});
    return true;
  }
  return false;
}

void Hopper::record(const LogView* view) {
  if (view == nullptr) return;
  const LogView& log = *view;
  if (last_recorded_step_ == step_index || recorded >= log.capacity) return;
  const long k = recorded;
  const StepState& st = state;
  log.t[k] = t;
  std::copy(st.q, st.q + 6, log.q + 6 * k);
  std::copy(st.v, st.v + 6, log.v + 6 * k);
  std::copy(st.a, st.a + 6, log.a + 6 * k);
  std::copy(st.tau, st.tau + 3, log.tau + 3 * k);
  std::copy(st.forces, st.forces + 4, log.contact_force + 4 * k);
  std::copy(st.impulse, st.impulse + 4, log.contact_impulse + 4 * k);
  std::copy(st.ground, st.ground + 4, log.ground + 4 * k);
  log.contact_mode[2 * k] = static_cast<int8_t>(st.modes[0]);
  log.contact_mode[2 * k + 1] = static_cast<int8_t>(st.modes[1]);
  log.phase[k] = static_cast<int8_t>(control.phase);
  log.spring_force[2 * k] = control.spring_force[0];
  log.spring_force[2 * k + 1] = control.spring_force[1];
  log.spring_stiffness[k] = control.spring_stiffness;
  log.actuator_work[k] = st.work_actuator;
  log.contact_work[k] = st.work_contact;
  std::copy(st.normals, st.normals + 4, log.contact_normal + 4 * k);
  log.push_force[2 * k] = st.push_force[0];
  log.push_force[2 * k + 1] = st.push_force[1];
  log.push_work[k] = st.work_push;
  log.push_impulse[2 * k] = st.push_impulse[0];
  log.push_impulse[2 * k + 1] = st.push_impulse[1];
  recorded = k + 1;
  last_recorded_step_ = step_index;
}

void Hopper::run(pinocchio::Data& data, const LogView* log, long steps, bool finish,
                 const std::atomic<bool>& interrupt, std::atomic<long>& steps_done) {
  const Settings& s = settings;
  record(log);
  int prev[2] = {state.modes[0], state.modes[1]};
  long pending = 0;
  try {
    for (long n = 0; n < steps; ++n) {
      if (interrupt.load(std::memory_order_relaxed)) {
        set_stop(kInterrupted, kInterrupt, {});
        break;
      }
      const double before_t = t;
      const StepState before = state;
      if (!step(data)) break;
      for (int i = 0; i < 2; ++i) {
        const bool now = state.modes[i] != kFree;
        if (now != (prev[i] != kFree)) {
          const EventKind kind = now ? kTouchdown : kLiftOff;
          events.push_back({t, static_cast<int8_t>(i), static_cast<int8_t>(kind)});
        }
        prev[i] = state.modes[i];
      }
      if (check_after_step()) break;
      if (observe(&before_t, &before)) break;
      if (step_index % s.log_every == 0) record(log);
      if (++pending == 1024) {
        steps_done.fetch_add(pending, std::memory_order_relaxed);
        pending = 0;
      }
    }
  } catch (const ControllerInterrupt&) {
    set_stop(kInterrupted, kInterrupt, {});
  } catch (...) {
    error = std::current_exception();
    set_stop(kInterrupted, kControllerError, {});
  }
  steps_done.fetch_add(pending, std::memory_order_relaxed);
  if (stop.status == kRunning && finish) {
    stop.status = kCompleted;
    stop.step = step_index;
    stop.t = t;
  }
  // The final state is always recorded.
  record(log);
}

void run_batch(std::vector<Hopper>& hoppers, const std::vector<LogView>& logs, long steps,
               bool finish, int threads, const std::atomic<bool>& interrupt,
               std::atomic<long>& steps_done) {
  std::atomic<std::size_t> next{0};
  auto worker = [&]() {
    pinocchio::Data data(hoppers.empty() ? pinocchio::Model() : hoppers[0].robot->model);
    for (;;) {
      const std::size_t i = next.fetch_add(1);
      if (i >= hoppers.size()) break;
      if (hoppers[i].stop.status != kRunning) continue;  // stopped earlier: nothing to run
      hoppers[i].run(data, logs.empty() ? nullptr : &logs[i], steps, finish, interrupt,
                     steps_done);
    }
  };
  const int extra = std::max(0, std::min<int>(threads, static_cast<int>(hoppers.size())) - 1);
  std::vector<std::thread> pool;
  pool.reserve(extra);
  for (int k = 0; k < extra; ++k) pool.emplace_back(worker);
  worker();
  for (auto& th : pool) th.join();
}

}  // namespace hopperpin
