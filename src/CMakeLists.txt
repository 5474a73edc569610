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
    control/insertion_cycle.cpp
    control/target_prediction.cpp
    paper.cpp
    random.cpp
    json_writer.cpp
    number_format.cpp
    error_statistics.cpp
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
    sensing/potential_estimator.cpp
    sensing/curvature_feedback.cpp
    sensing/gain_bias_estimator.cpp
  PUBLIC_DEPS pbn::core)

# pbn::safety: no-go zones (libccd).
find_package(PkgConfig REQUIRED)
pkg_check_modules(CCD REQUIRED IMPORTED_TARGET ccd)
pbn_add_library(safety
  SOURCES safety/no_go.cpp
  PUBLIC_DEPS pbn::core
  PRIVATE_DEPS PkgConfig::CCD)

# pbn::config: the configuration layer. The strict TOML reader (ConfigError with file:line:col,
# key and range) and scenario files: the Mission (what an insertion needs anywhere) and the
# Scenario (a Mission plus the simulated plant, noise and seed).
pbn_add_library(config
  SOURCES config/scenario.cpp
  PUBLIC_DEPS pbn::core pbn::sensing pbn::safety tomlplusplus::tomlplusplus)

# pbn::sim: closed-loop simulation.
pbn_add_library(sim
  SOURCES
    sim/metrics.cpp
    sim/kinematic_loop.cpp
    sim/synthetic_insertion.cpp
    sim/needle_plant.cpp
    sim/simulator.cpp
    sim/study.cpp
    sim/robustness.cpp
  PUBLIC_DEPS pbn::core pbn::sensing pbn::safety pbn::config Threads::Threads
  PRIVATE_DEPS NLopt::nlopt)

# ---- the bench: CAN, CANopen, interrogator, executive, telemetry (LCM) ----
# LCM 1.3.1 in Debian ships lcm.pc only (it needs glib's .pc files), so the library and lcm-gen
# are found directly; the C++ headers of lcmtypes/*.lcm are generated at build time.
find_library(LCM_LIBRARY lcm REQUIRED)
find_path(LCM_INCLUDE_DIR lcm/lcm-cpp.hpp REQUIRED)
find_program(LCM_GEN lcm-gen REQUIRED)
pkg_check_modules(SOCKETCAN REQUIRED IMPORTED_TARGET libsocketcan)
file(GLOB PBN_LCM_TYPES CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/lcmtypes/*.lcm)
set(PBN_LCM_CPP_DIR ${PROJECT_BINARY_DIR}/lcmtypes/cpp)
set(PBN_LCM_HEADERS "")
foreach(t ${PBN_LCM_TYPES})
  get_filename_component(n ${t} NAME_WE)
  list(APPEND PBN_LCM_HEADERS ${PBN_LCM_CPP_DIR}/pbn/${n}.hpp)
endforeach()
add_custom_command(OUTPUT ${PBN_LCM_HEADERS}
  COMMAND ${LCM_GEN} -x --cpp-hpath ${PBN_LCM_CPP_DIR} ${PBN_LCM_TYPES}
  DEPENDS ${PBN_LCM_TYPES} COMMENT "lcm-gen: C++ headers of pbn's LCM types")
add_custom_target(pbn_lcmtypes_cpp DEPENDS ${PBN_LCM_HEADERS})
add_library(pbn_lcmtypes INTERFACE)
add_dependencies(pbn_lcmtypes pbn_lcmtypes_cpp)
target_include_directories(pbn_lcmtypes INTERFACE $<BUILD_INTERFACE:${PBN_LCM_CPP_DIR}> $<BUILD_INTERFACE:${LCM_INCLUDE_DIR}>)
target_link_libraries(pbn_lcmtypes INTERFACE $<BUILD_INTERFACE:${LCM_LIBRARY}>)

# pbn::drivers: CAN transports, the CANopen master and simulated drives, the interrogator
# receiver and the real-time executive. They know no needle and no controller.
pbn_add_library(drivers
  SOURCES
    can/can_bus.cpp
    can/udp_bus.cpp
    can/socketcan_bus.cpp
    canopen/codec.cpp
    canopen/drive.cpp
    canopen/drive_network.cpp
    canopen/simulated_drive.cpp
    interrogator/datagram.cpp
    interrogator/receiver.cpp
    interrogator/stream_protocols.cpp
    interrogator/stream_client.cpp
    rt/executive.cpp
    rt/deferred_text.cpp
  PUBLIC_DEPS Threads::Threads
  PRIVATE_DEPS PkgConfig::SOCKETCAN)

# pbn::bench: the bench controller (pbn-controller): its configuration, the cycle, telemetry and
# replay. It links no simulator: it reads the scenario file's Mission only.
pbn_add_library(bench
  SOURCES
    bench/bench_config.cpp
    bench/bench_state.cpp
    bench/command_guard.cpp
    bench/telemetry_pack.cpp
    bench/bench_controller.cpp
    bench/bench_recovery.cpp
    bench/bench_target.cpp
    bench/target_input.cpp
    bench/drives_only.cpp
    bench/telemetry.cpp
    bench/replay.cpp
    bench/run_record.cpp
    bench/sense_monitor.cpp
  PUBLIC_DEPS pbn::config pbn::drivers pbn::sensing pbn::safety Threads::Threads
  PRIVATE_DEPS $<BUILD_INTERFACE:pbn_lcmtypes>)
target_link_libraries(pbn_bench PUBLIC $<BUILD_INTERFACE:${LCM_LIBRARY}> $<INSTALL_INTERFACE:lcm>)
# The run record names the build: the version, and the source's commit as of configuring.
execute_process(COMMAND git -C ${PROJECT_SOURCE_DIR} rev-parse --short=12 HEAD OUTPUT_VARIABLE PBN_SOURCE_COMMIT
                OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
set_source_files_properties(bench/run_record.cpp PROPERTIES
  COMPILE_DEFINITIONS "PBN_VERSION=\"${PROJECT_VERSION}\";PBN_SOURCE_COMMIT=\"${PBN_SOURCE_COMMIT}\"")

# pbn::virtual_bench: four simulated drives, the simulated needle and an interrogator, for
# pbn-virtual-bench and the tests; the only bench target that links the simulator.
pbn_add_library(virtual_bench
  SOURCES virtual_bench/virtual_bench.cpp virtual_bench/interrogator_server.cpp
  PUBLIC_DEPS pbn::bench pbn::sim pbn::drivers)

# pbn::igtl: the OpenIGTLink server of pbn-igtl (3D Slicer and other image-guided-therapy tools,
# docs/slicer.md), with Debian's libopenigtlink-dev (1.11, protocol version 2). It knows no LCM
# (the app does that side) and links no bench. Not installed: pbn-igtl and its tests use it.
find_path(IGTL_INCLUDE_DIR igtlMessageBase.h PATH_SUFFIXES openigtlink)
find_library(IGTL_LIBRARY OpenIGTLink)
if(NOT IGTL_INCLUDE_DIR OR NOT IGTL_LIBRARY)
  message(FATAL_ERROR "pbn: OpenIGTLink not found; scripts/setup-deps.sh installs libopenigtlink-dev")
endif()
add_library(pbn_igtl STATIC igtl/igtl_server.cpp)
target_include_directories(pbn_igtl SYSTEM PUBLIC ${IGTL_INCLUDE_DIR})
target_link_libraries(pbn_igtl PUBLIC pbn::config ${IGTL_LIBRARY} PRIVATE pbn_warnings)
add_library(pbn::igtl ALIAS pbn_igtl)

# The Java jar of the same types, for lcm-spy (CLASSPATH=build/lcmtypes/pbn_lcmtypes.jar).
find_package(Java COMPONENTS Development)
if(Java_FOUND AND EXISTS /usr/share/java/lcm.jar)
  include(UseJava)
  set(PBN_LCM_JAVA_DIR ${PROJECT_BINARY_DIR}/lcmtypes/java)
  set(PBN_LCM_JAVA "")
  foreach(t ${PBN_LCM_TYPES})
    get_filename_component(n ${t} NAME_WE)
    list(APPEND PBN_LCM_JAVA ${PBN_LCM_JAVA_DIR}/pbn/${n}.java)
  endforeach()
  add_custom_command(OUTPUT ${PBN_LCM_JAVA}
    COMMAND ${LCM_GEN} -j --jpath ${PBN_LCM_JAVA_DIR} ${PBN_LCM_TYPES}
    DEPENDS ${PBN_LCM_TYPES} COMMENT "lcm-gen: Java classes of pbn's LCM types")
  add_jar(pbn_lcmtypes_jar SOURCES ${PBN_LCM_JAVA} INCLUDE_JARS /usr/share/java/lcm.jar
          OUTPUT_NAME pbn_lcmtypes OUTPUT_DIR ${PROJECT_BINARY_DIR}/lcmtypes)
else()
  message(WARNING "No JDK or /usr/share/java/lcm.jar: the lcm-spy jar is not built (scripts/setup-deps.sh installs both)")
endif()
