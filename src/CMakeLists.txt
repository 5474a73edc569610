# pbn::core: geometry (SE(3), PTF, reference paths), the needle model and the controller.
pbn_add_library(core
  SOURCES
    geometry/se3.cpp
    geometry/ptf.cpp
    geometry/reference_path.cpp
    needle/pbn_model.cpp
    needle/permissibility.cpp
    control/nlgl.cpp
    control/adrc.cpp
    control/offset_qp.cpp
    control/tip_programming.cpp
    control/controller.cpp
    paper.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS NLopt::nlopt)

# pbn::sensing: FBG peaks to strain, curvature, shape and tip pose (Section IV).
pbn_add_library(sensing
  SOURCES
    sensing/sensor_config.cpp
    sensing/peak_assignment.cpp
    sensing/curvature_fit.cpp
    sensing/shape_memory.cpp
    sensing/pipeline.cpp
    sensing/forward_model.cpp
  PUBLIC_DEPS pbn::core)

# pbn::safety: no-go zones (libccd).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CCD REQUIRED IMPORTED_TARGET ccd)
pbn_add_library(safety
  SOURCES safety/no_go.cpp
  PUBLIC_DEPS Eigen3::Eigen
  PRIVATE_DEPS PkgConfig::CCD)

# pbn::sim: closed-loop simulation.
pbn_add_library(sim
  SOURCES
    sim/metrics.cpp
    sim/kinematic_loop.cpp
    sim/synthetic_insertion.cpp
    sim/scenario.cpp
    sim/needle_plant.cpp
    sim/simulator.cpp
    sim/study.cpp
  PUBLIC_DEPS pbn::core pbn::sensing pbn::safety Threads::Threads
  PRIVATE_DEPS tomlplusplus::tomlplusplus NLopt::nlopt)
target_include_directories(pbn_sim PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
