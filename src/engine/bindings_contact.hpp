// The ground law's own entries of the extension, for the tests that hold the compiled
// law to the Python one (hopperpin/world/contact.py) bit for bit.
#pragma once

#include <nanobind/nanobind.h>

namespace hopperpin {

// Adds contact_jacobian to the module.
void bind_contact(nanobind::module_& m);

}  // namespace hopperpin
