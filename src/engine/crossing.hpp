// What crosses between Python and the engine, by name: the Fields reader of parameter
// dicts (the reader the compiled controllers' from_params take), codes by the names of
// the seam's tables, and the export of what the engine was built with (the extension's
// SEAM, which hopperpin.engine.compiled.load_engine compares with hopperpin/seam.py).
//
// Used by the bindings only (bindings.cpp): it needs nanobind.
#pragma once

#include <nanobind/nanobind.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstdint>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "control/memory.hpp"
#include "control/registry.hpp"
#include "generated/seam.hpp"

namespace hopperpin {

// The code of `name` in a table of the seam, or a ValueError naming it and the table.
inline int code_of(const std::string& name, const char* const* names, int count,
                   const std::string& what) {
  for (int k = 0; k < count; ++k) {
    if (name == names[k]) return k;
  }
  std::string known;
  for (int k = 0; k < count; ++k) known += (k ? ", " : "") + std::string(names[k]);
  const std::string message = what + ": unknown name '" + name + "' (one of " + known + ")";
  throw nanobind::value_error(message.c_str());
}

// Reads the fields of a parameter dict, refusing a missing or unexpected key:
// the Python dataclass and the C++ struct must name the same fields. (The reader the
// compiled controllers' from_params take.)
class Fields {
 public:
  Fields(const nanobind::dict& d, std::string what) : d_(d), what_(std::move(what)) {}
  double num(const char* key) { return nanobind::cast<double>(get(key)); }
  bool flag(const char* key) { return nanobind::cast<bool>(get(key)); }
  long whole(const char* key) {
    nanobind::handle h = get(key);
    if (!nanobind::isinstance<nanobind::int_>(h) || nanobind::isinstance<nanobind::bool_>(h)) {
      throw nanobind::value_error((name(key) + " must be an integer").c_str());
    }
    return nanobind::cast<long>(h);
  }
  // Exactly n numbers.
  std::vector<double> numbers(const char* key, std::size_t n) {
    auto x = nanobind::cast<std::vector<double>>(get(key));
    if (x.size() != n) {
      const std::string message = name(key) + " must hold " + std::to_string(n) +
                                  " numbers, not " + std::to_string(x.size());
      throw nanobind::value_error(message.c_str());
    }
    return x;
  }
  bool is_none(const char* key) { return get(key).is_none(); }
  // A nested dict, read by its own Fields (whose done() the caller calls).
  Fields table(const char* key) {
    return Fields(nanobind::cast<nanobind::dict>(get(key)), name(key));
  }
  // A name of a seam table (`count` names), as its code.
  int code(const char* key, const char* const* names, int count) {
    return code_of(nanobind::cast<std::string>(get(key)), names, count, name(key));
  }
  // The same, or `none` for None.
  int code_or(const char* key, const char* const* names, int count, int none) {
    nanobind::handle h = get(key);
    if (h.is_none()) return none;
    return code_of(nanobind::cast<std::string>(h), names, count, name(key));
  }
  void done() {
    for (auto item : d_) {
      const std::string key = nanobind::cast<std::string>(item.first);
      if (!used_.count(key)) {
        throw nanobind::value_error((what_ + ": the engine has no field " + key).c_str());
      }
    }
  }

 private:
  std::string name(const char* key) const { return what_ + "." + key; }
  nanobind::handle get(const char* key) {
    if (!d_.contains(key)) throw nanobind::value_error((what_ + ": missing field " + key).c_str());
    used_.insert(key);
    return d_[key];
  }
  nanobind::dict d_;  // a reference of its own: callers may pass a temporary
  std::string what_;
  std::set<std::string> used_;
};

// numpy's type code of a channel's C++ type.
template <class T>
const char* dtype_code();
template <>
inline const char* dtype_code<double>() {
  return "f8";
}
template <>
inline const char* dtype_code<int8_t>() {
  return "i1";
}

// What the engine was built with, in the layout of hopperpin.seam.tables(): the loop
// channels as LogView and Hopper::record know them, the code tables, the hop fields, the
// settings and the constants (load_engine compares them with the seam).
inline nanobind::dict seam_built() {
  nanobind::dict d;
  nanobind::list channels, hop_fields, settings;
#define HOPPERPIN_EXPORT_CHANNEL(name, type, width) \
  channels.append(nanobind::make_tuple(#name, width, dtype_code<type>()));
  HOPPERPIN_LOOP_CHANNELS(HOPPERPIN_EXPORT_CHANNEL)
#undef HOPPERPIN_EXPORT_CHANNEL
  d["channels"] = channels;
  nanobind::dict codes;
#define HOPPERPIN_EXPORT_CODES(table, names, count)     \
  {                                                     \
    nanobind::list list;                                      \
    for (int k = 0; k < count; ++k) list.append(names[k]); \
    codes[#table] = list;                               \
  }
  HOPPERPIN_CODE_TABLES(HOPPERPIN_EXPORT_CODES)
#undef HOPPERPIN_EXPORT_CODES
  d["codes"] = codes;
  d["running"] = static_cast<int>(kRunning);
#define HOPPERPIN_EXPORT_HOP_FIELD(name) hop_fields.append(#name);
  HOPPERPIN_HOP_FIELDS(HOPPERPIN_EXPORT_HOP_FIELD)
#undef HOPPERPIN_EXPORT_HOP_FIELD
  d["hop_fields"] = hop_fields;
#define HOPPERPIN_EXPORT_SETTING(name, type) settings.append(#name);
  HOPPERPIN_SETTINGS(HOPPERPIN_EXPORT_SETTING)
#undef HOPPERPIN_EXPORT_SETTING
  d["settings"] = settings;
  nanobind::dict constants;
#define HOPPERPIN_EXPORT_CONSTANT(name, value) constants[#name] = value;
  HOPPERPIN_CONSTANTS(HOPPERPIN_EXPORT_CONSTANT)
#undef HOPPERPIN_EXPORT_CONSTANT
  d["constants"] = constants;
  nanobind::dict memory;
#define HOPPERPIN_EXPORT_MEMORY(Type, kind) \
  memory[#kind] = memory_names<Type::Memory>();
  HOPPERPIN_COMPILED_CONTROLLERS(HOPPERPIN_EXPORT_MEMORY)
#undef HOPPERPIN_EXPORT_MEMORY
  d["memory"] = memory;
  return d;
}

}  // namespace hopperpin
