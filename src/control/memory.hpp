// A compiled controller's memory: what it keeps between calls, as a struct of the fields
// hopperpin/seam.py declares for its kind (COMPILED_CONTROLLERS), and its crossing to
// Python as a vector of doubles in that order (a saved state, an apex).
//
// Python counterpart: the controllers' memory() and set_memory() (hopperpin/control/), by
// the same field names.
#pragma once

#include <cmath>
#include <cstddef>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "generated/seam.hpp"

namespace hopperpin {

// The body of a memory struct from the seam's X-macro of its fields:
//   struct HoppingMemory { HOPPERPIN_MEMORY_STRUCT(HOPPERPIN_MEMORY_HOPPING) };
// Its members (zero at first), their count kSize, and visit(f), which calls
// f(name, member) for each in the seam's order.
#define HOPPERPIN_MEMORY_MEMBER(name, type) type name{};
#define HOPPERPIN_MEMORY_COUNT(name, type) +1
#define HOPPERPIN_MEMORY_VISIT(name, type) f(#name, name);
#define HOPPERPIN_MEMORY_STRUCT(FIELDS)                            \
  FIELDS(HOPPERPIN_MEMORY_MEMBER)                                  \
  static constexpr std::size_t kSize = 0 FIELDS(HOPPERPIN_MEMORY_COUNT); \
  template <class F>                                               \
  void visit([[maybe_unused]] F&& f) {                             \
    FIELDS(HOPPERPIN_MEMORY_VISIT)                                 \
  }                                                                \
  template <class F>                                               \
  void visit([[maybe_unused]] F&& f) const {                       \
    FIELDS(HOPPERPIN_MEMORY_VISIT)                                 \
  }

// A field as the double that crosses.
inline double memory_value(double x) { return x; }
inline double memory_value(int x) { return static_cast<double>(x); }
inline double memory_value(bool x) { return x ? 1.0 : 0.0; }
inline double memory_value(Phase x) { return static_cast<double>(x); }

// A double that crossed, into its field (`who` names the field in an error).
inline void restore_value(double x, double& out, const std::string&) { out = x; }
inline void restore_value(double x, int& out, const std::string&) { out = static_cast<int>(x); }
inline void restore_value(double x, bool& out, const std::string&) { out = x != 0.0; }
inline void restore_value(double x, Phase& out, const std::string& who) {
  if (!(x >= 0.0 && x < kPhaseCount && x == std::floor(x))) {
    std::ostringstream text;
    text << who << " = " << x << ": not a phase code (0 to " << kPhaseCount - 1 << ")";
    throw std::invalid_argument(text.str());
  }
  out = static_cast<Phase>(static_cast<int>(x));
}

// The memory as a vector, in the seam's order.
template <class Memory>
std::vector<double> memory_vector(const Memory& m) {
  std::vector<double> out;
  out.reserve(Memory::kSize);
  m.visit([&](const char*, const auto& field) { out.push_back(memory_value(field)); });
  return out;
}

// The memory's field names, in the seam's order.
template <class Memory>
std::vector<std::string> memory_names() {
  std::vector<std::string> out;
  const Memory m{};
  m.visit([&](const char* name, const auto&) { out.emplace_back(name); });
  return out;
}

// Restores a memory from its vector; `controller` names the controller in an error (a
// vector of another size, a code out of its table).
template <class Memory>
void set_memory_vector(Memory& m, const std::vector<double>& x, const char* controller) {
  if (x.size() != Memory::kSize) {
    throw std::invalid_argument(std::string(controller) + " memory: " +
                                std::to_string(Memory::kSize) + " values expected, " +
                                std::to_string(x.size()) + " given");
  }
  Memory restored = m;  // all or nothing
  std::size_t i = 0;
  restored.visit([&](const char* name, auto& field) {
    restore_value(x[i++], field, std::string(controller) + " memory " + name);
  });
  m = restored;
}

}  // namespace hopperpin
