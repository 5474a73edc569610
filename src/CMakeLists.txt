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

# pbn::sim: closed-loop simulation.
pbn_add_library(sim
  SOURCES
    sim/kinematic_loop.cpp
  PUBLIC_DEPS pbn::core)
