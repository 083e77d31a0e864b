// The controllers the compiled engine runs itself: one line each, its C++ type and its
// kind, the name its Python class gives in compiled_spec() and the key of its memory in
// hopperpin/seam.py COMPILED_CONTROLLERS. The engine's Controller variant, the bindings'
// add_native and the exported memory layouts are made from this list.
//
// To add one: its source (with the members below), a line here, its kind and memory
// fields in the seam, and the Python controller's compiled_spec(). Every type has the
// same members, which the engine calls through std::visit with no catch-all, so a type
// that lacks one does not compile:
//
//   using Memory = ...;  // its memory struct: HOPPERPIN_MEMORY_STRUCT (memory.hpp)
//   template <class Reader> static T from_params(const Robot*, Reader&);  // by field name
//   void attach(const Terrain*, ChainCache*);  // the hopper's ground and chain cache
//   void reset(double t, const double* q, const double* v);
//   void compute(double t, const double* q, const double* v, pinocchio::Data&,
//                ControlOutput&);
//   bool has_event() const;  // and, if it has events:
//   double event_value(const double* q, const double* v);  // > 0 while the phase holds
//   std::vector<double> memory() const;
//   void set_memory(const std::vector<double>&);  // throws on a wrong size or code
#pragma once

#include "control/hopping.hpp"
#include "control/passive.hpp"
#include "generated/seam.hpp"

#define HOPPERPIN_COMPILED_CONTROLLERS(X) \
  X(HoppingController, hopping)           \
  X(JointHold, joint_hold)                \
  X(HeldTorque, held_torque)

namespace hopperpin {

// Each registered kind is one of the seam's, with its number of memory fields (their
// names are compared at import, hopperpin.engine.compiled.load_engine), and the seam
// has no kind left unregistered.
#define HOPPERPIN_CHECK_CONTROLLER(Type, kind)                                              \
  static_assert(Type::Memory::kSize == compiled_kind::kMemorySize[compiled_kind::kind], \
                #Type "'s memory has another number of fields than the seam's " #kind);
HOPPERPIN_COMPILED_CONTROLLERS(HOPPERPIN_CHECK_CONTROLLER)
#undef HOPPERPIN_CHECK_CONTROLLER
#define HOPPERPIN_COUNT_CONTROLLER(Type, kind) +1
static_assert(0 HOPPERPIN_COMPILED_CONTROLLERS(HOPPERPIN_COUNT_CONTROLLER) == compiled_kind::kCount,
              "a compiled controller of hopperpin/seam.py is not registered here");
#undef HOPPERPIN_COUNT_CONTROLLER

}  // namespace hopperpin
