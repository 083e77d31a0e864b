// The hopper's Pinocchio model rebuilt from the Python model's numbers (robot.hpp); the
// joint types cross by the names of the seam's JOINT_TYPES (hopperpin/seam.py).
#include "robot/robot.hpp"

#include <stdexcept>
#include <string>

#include <pinocchio/multibody/joint/joints.hpp>

namespace hopperpin {

pinocchio::Model build_chain(const std::vector<JointType>& joint_types,
                             const std::vector<std::array<double, 3>>& placements,
                             const std::vector<std::array<double, 10>>& inertias,
                             double gravity) {
  if (joint_types.size() != placements.size() || joint_types.size() != inertias.size()) {
    throw std::invalid_argument("joint_types, placements and inertias differ in length");
  }
  pinocchio::Model model;
  for (std::size_t j = 0; j < joint_types.size(); ++j) {
    pinocchio::SE3 placement = pinocchio::SE3::Identity();
    placement.translation() << placements[j][0], placements[j][1], placements[j][2];
    const auto parent = static_cast<pinocchio::JointIndex>(j);
    const std::string name = "joint" + std::to_string(j + 1);
    pinocchio::JointIndex id = 0;
    switch (joint_types[j]) {
      case kPrismaticX:
        id = model.addJoint(parent, pinocchio::JointModelPX(), placement, name);
        break;
      case kPrismaticZ:
        id = model.addJoint(parent, pinocchio::JointModelPZ(), placement, name);
        break;
      case kRevoluteY:
        id = model.addJoint(parent, pinocchio::JointModelRY(), placement, name);
        break;
      default:
        throw std::invalid_argument("joint " + std::to_string(j + 1) + ": unknown joint type " +
                                    std::to_string(static_cast<int>(joint_types[j])));
    }
    const auto& p = inertias[j];
    pinocchio::Symmetric3 rotational;
    rotational.data() << p[4], p[5], p[6], p[7], p[8], p[9];
    // Assigned, not appended: appendBodyToJoint would transform and add, and the
    // values must be the Python model's bit for bit.
    model.inertias[id] = pinocchio::Inertia(p[0], Eigen::Vector3d(p[1], p[2], p[3]), rotational);
  }
  model.gravity.linear() << 0.0, 0.0, -gravity;
  return model;
}

}  // namespace hopperpin
