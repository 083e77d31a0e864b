#include "engine/bindings_contact.hpp"

#include <nanobind/stl/array.h>
#include <nanobind/stl/tuple.h>
#include <nanobind/stl/vector.h>

#include <array>
#include <tuple>
#include <vector>

#include "world/contact.hpp"

namespace nb = nanobind;

namespace hopperpin {

namespace {

using Row = std::vector<double>;

// GroundContact(ground, dt).jacobian(state..., h), as (values, mode, 4 x 11 rows):
// ground = (K_n, D_n, K_t, D_t, mu), state = (z_H, xd_H, zd_H, x_g, z_g).
std::tuple<Row, int, std::vector<Row>> contact_jacobian(const std::array<double, 5>& ground,
                                                        double dt,
                                                        const std::array<double, 5>& state,
                                                        double h) {
  const GroundParams p{ground[0], ground[1], ground[2], ground[3], ground[4]};
  const ContactJacobian J =
      GroundContact(p, dt).jacobian(state[0], state[1], state[2], state[3], state[4], h);
  std::vector<Row> rows;
  for (const auto& row : J.d) rows.emplace_back(row, row + kJacobianInputs);
  return {Row(J.value, J.value + kJacobianOutputs), J.mode, rows};
}

}  // namespace

void bind_contact(nb::module_& m) {
  m.def("contact_jacobian", &contact_jacobian, nb::arg("ground"), nb::arg("dt"),
        nb::arg("state"), nb::arg("h"),
        "The compiled ground law's GroundContact(ground, dt).jacobian(*state, h): ground = "
        "(K_n, D_n, K_t, D_t, mu), state = (z_H, xd_H, zd_H, x_g, z_g); returns (values, "
        "mode, rows).");
}

}  // namespace hopperpin
