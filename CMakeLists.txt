cmake_minimum_required(VERSION 3.18)
project(cartpush LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(CARTPUSH_BUILD_TESTS "Build the C++ tests (run with ctest)" OFF)

find_package(Python 3.11 REQUIRED COMPONENTS Interpreter Development.Module)

# Pinocchio, Eigen and Boost come from PyPI (cmeel wheels); `python -m cmeel cmake`
# prints their prefix(es), ':'-separated.
execute_process(
  COMMAND "${Python_EXECUTABLE}" -m cmeel cmake
  OUTPUT_VARIABLE CMEEL_PREFIXES
  OUTPUT_STRIP_TRAILING_WHITESPACE
  RESULT_VARIABLE cmeel_result)
if(NOT cmeel_result EQUAL 0)
  message(FATAL_ERROR "`python -m cmeel cmake` failed: install pin (pip install pin)")
endif()
string(REPLACE ":" ";" CMEEL_PREFIXES "${CMEEL_PREFIXES}")
list(APPEND CMAKE_PREFIX_PATH ${CMEEL_PREFIXES})
list(GET CMEEL_PREFIXES 0 CMEEL_PREFIX)

find_package(pinocchio REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

add_library(cartpush_cpp STATIC
  cpp/src/local_coordinates.cpp
  cpp/src/planar_arm.cpp
  cpp/src/dual_arm.cpp
  cpp/src/controllers.cpp
  cpp/src/arm_drive.cpp
  cpp/src/benchmark_kinematics.cpp
  cpp/src/benchmark_controller.cpp
  cpp/src/can/mit_protocol.cpp
  cpp/src/can/can_bus.cpp
  cpp/src/can/socketcan.cpp
  cpp/src/can/sim_motor.cpp
  cpp/src/can/motor_group.cpp
  cpp/src/runtime.cpp
  cpp/src/hybrid_astar.cpp
  cpp/src/obstacle_heuristic.cpp
  cpp/src/free_space_heuristic.cpp
  cpp/src/distance_transform.cpp
  cpp/src/reeds_shepp.cpp
  cpp/src/riccati_qp.cpp)
target_include_directories(cartpush_cpp PUBLIC cpp/include)
find_package(Threads REQUIRED)
target_link_libraries(cartpush_cpp PUBLIC pinocchio::pinocchio_default pinocchio::pinocchio_parsers Threads::Threads)
target_compile_options(cartpush_cpp PRIVATE -Wall -Wextra)

pybind11_add_module(_core MODULE cpp/bindings/module.cpp cpp/bindings/kinematics.cpp cpp/bindings/controllers.cpp cpp/bindings/hardware.cpp cpp/bindings/planning.cpp cpp/bindings/riccati_qp.cpp)
target_link_libraries(_core PRIVATE cartpush_cpp)
# The installed module finds Pinocchio's shared libraries in the cmeel prefix that
# pip installs beside it in site-packages: no LD_LIBRARY_PATH needed.
set_target_properties(_core PROPERTIES INSTALL_RPATH "$ORIGIN/../cmeel.prefix/lib")
target_compile_definitions(_core PRIVATE CARTPUSH_VERSION="${SKBUILD_PROJECT_VERSION}")

install(TARGETS _core DESTINATION cartpush)
install(DIRECTORY urdf/ DESTINATION cartpush/urdf FILES_MATCHING PATTERN "*.urdf")

if(CARTPUSH_BUILD_TESTS)
  enable_testing()
  # Test binaries run from the build tree after `pip install`: they find Pinocchio in the
  # interpreter's site-packages (the same pinned version the module was built against).
  execute_process(
    COMMAND "${Python_EXECUTABLE}" -c "import sysconfig; print(sysconfig.get_paths()['platlib'])"
    OUTPUT_VARIABLE PY_PLATLIB OUTPUT_STRIP_TRAILING_WHITESPACE)
  set(CARTPUSH_TEST_RPATH "${PY_PLATLIB}/cmeel.prefix/lib;${CMEEL_PREFIX}/lib")
  function(cartpush_test name)
    add_executable(${name} cpp/tests/${name}.cpp)
    target_link_libraries(${name} PRIVATE cartpush_cpp)
    set_target_properties(${name} PROPERTIES BUILD_RPATH "${CARTPUSH_TEST_RPATH}")
    add_test(NAME ${name} COMMAND ${name} ${ARGN})
  endfunction()
  cartpush_test(test_kinematics "${CMAKE_CURRENT_SOURCE_DIR}/urdf/cartpush_robot.urdf")
  cartpush_test(test_controllers "${CMAKE_CURRENT_SOURCE_DIR}/urdf/cartpush_robot.urdf")
  cartpush_test(test_can)
  cartpush_test(test_realtime)
  cartpush_test(test_search)
endif()
