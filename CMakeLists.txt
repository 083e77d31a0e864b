# hopperpin's compiled engine: a nanobind extension on Pinocchio's C++ library.
#
# Built by scikit-build-core from `pip install .` (pyproject.toml). Pinocchio's
# headers and CMake configuration come with the `pin` wheel (through cmeel), Eigen's
# with `cmeel-eigen`. The extension uses Pinocchio's precompiled algorithms
# (libpinocchio_default), so it is tied to the exact `pin` version it was built
# against; hopperpin/engine/compiled.py checks that at import.
cmake_minimum_required(VERSION 3.18...3.31)
project(hopperpin LANGUAGES NONE)

include(CheckLanguage)
check_language(CXX)
if(NOT CMAKE_CXX_COMPILER)
  message(FATAL_ERROR
    "hopperpin: no C++ compiler found. Install one (Debian/Ubuntu: apt-get install g++; "
    "Fedora: dnf install gcc-c++; macOS: xcode-select --install) and run pip install again.")
endif()
enable_language(CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

if(NOT SKBUILD)
  message(WARNING "This CMake project is meant to be built by pip (scikit-build-core): "
                  "pip install -e . from the repository's root.")
endif()

find_package(Python 3.10 COMPONENTS Interpreter Development.Module REQUIRED)

# Pinocchio's CMake configuration lives in the pin wheel's cmeel prefix.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE HOPPERPIN_CMEEL_PREFIX OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE HOPPERPIN_CMEEL_RESULT ERROR_QUIET)
if(NOT HOPPERPIN_CMEEL_RESULT EQUAL 0)
  message(FATAL_ERROR
    "hopperpin: cannot find Pinocchio's C++ library: the Python package cmeel (a dependency "
    "of pin) is missing. Install the build requirements: pip install 'pin==4.1.0' cmeel-eigen "
    "cmeel-urdfdom-headers nanobind scikit-build-core.")
endif()
list(APPEND CMAKE_PREFIX_PATH "${HOPPERPIN_CMEEL_PREFIX}")

find_package(Eigen3 CONFIG QUIET)
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR
    "hopperpin: Eigen's headers are missing. Install them: pip install cmeel-eigen.")
endif()
find_package(pinocchio CONFIG QUIET)
if(NOT pinocchio_FOUND)
  message(FATAL_ERROR
    "hopperpin: Pinocchio's C++ headers are missing or incomplete. Install them: "
    "pip install 'pin==4.1.0' cmeel-urdfdom-headers.")
endif()

execute_process(
  COMMAND "${Python_EXECUTABLE}" -m nanobind --cmake_dir
  OUTPUT_VARIABLE nanobind_ROOT OUTPUT_STRIP_TRAILING_WHITESPACE)
find_package(nanobind CONFIG REQUIRED)

# The seam between the Python and the C++ engine is declared once, in hopperpin/seam.py;
# the C++ reads it as a header written from there at build time (generated/seam.hpp).
set(HOPPERPIN_SEAM_HEADER "${CMAKE_CURRENT_BINARY_DIR}/generated/seam.hpp")
add_custom_command(
  OUTPUT "${HOPPERPIN_SEAM_HEADER}"
  COMMAND "${Python_EXECUTABLE}" "${CMAKE_CURRENT_SOURCE_DIR}/hopperpin/seam.py"
          "${HOPPERPIN_SEAM_HEADER}"
  DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/hopperpin/seam.py"
  COMMENT "hopperpin: the seam's header from hopperpin/seam.py"
  VERBATIM)
add_custom_target(hopperpin_seam DEPENDS "${HOPPERPIN_SEAM_HEADER}")

nanobind_add_module(
  _engine NB_STATIC
  src/engine/bindings.cpp src/engine/engine.cpp src/engine/integrators.cpp
  src/engine/bindings_contact.cpp
  src/control/hopping.cpp src/robot/robot.cpp "${HOPPERPIN_SEAM_HEADER}")
add_dependencies(_engine hopperpin_seam)
# Sources include one another by their layer folder: #include "world/contact.hpp", and the
# seam's header as #include "generated/seam.hpp".
target_include_directories(_engine PRIVATE src "${CMAKE_CURRENT_BINARY_DIR}")
target_link_libraries(_engine PRIVATE pinocchio::pinocchio_default)
# The engine must equal the Python reference bit for bit: no fused multiply-adds,
# no fast-math reassociation, and no -march (Eigen's alignment must match the wheel's).
target_compile_options(_engine PRIVATE -ffp-contract=off -fno-fast-math)
# Find libpinocchio_default beside the extension's install in site-packages.
set_target_properties(_engine PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
install(TARGETS _engine LIBRARY DESTINATION hopperpin)
install(FILES urdf/hopper.urdf DESTINATION hopperpin/urdf)
