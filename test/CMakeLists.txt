find_package(GTest REQUIRED)
include(GoogleTest)

# pbn_add_test(NAME [ALLOC_COUNTER] LIBS...): one executable per module test file, its tests
# discovered by ctest. ALLOC_COUNTER links the global operator new replacement that counts
# allocations (test/alloc_counter.hpp).
function(pbn_add_test name)
  set(extra "")
  if(ARGV1 STREQUAL "ALLOC_COUNTER")
    set(extra alloc_counter.cpp)
    list(REMOVE_AT ARGN 0)
  endif()
  add_executable(test_${name} test_${name}.cpp ${extra})
  target_compile_definitions(test_${name} PRIVATE PBN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_libraries(test_${name} PRIVATE ${ARGN} GTest::gtest_main pbn_warnings)
  gtest_discover_tests(test_${name} DISCOVERY_TIMEOUT 60 PROPERTIES LABELS unit)
endfunction()

pbn_add_test(se3 pbn::core)
pbn_add_test(ptf pbn::core)
pbn_add_test(random pbn::core)
pbn_add_test(igtl pbn::igtl)
pbn_add_test(error_statistics pbn::core)
pbn_add_test(number_format pbn::core)
pbn_add_test(reference_path pbn::core)
pbn_add_test(nlgl pbn::core)
pbn_add_test(pbn_model pbn::core)
pbn_add_test(adrc pbn::core)
pbn_add_test(offset_qp pbn::core)
pbn_add_test(tip_programming pbn::core)
pbn_add_test(kinematic_loop pbn::sim)
pbn_add_test(controller ALLOC_COUNTER pbn::core)
pbn_add_test(insertion_cycle ALLOC_COUNTER pbn::core)
pbn_add_test(target_prediction ALLOC_COUNTER pbn::core)

# find_package(pbn) from a separate project against an installed copy.
add_test(NAME ConsumerFindsInstalledPbn
         COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/consumer/run.sh ${PROJECT_BINARY_DIR}
                 ${CMAKE_CURRENT_SOURCE_DIR}/consumer ${CMAKE_CURRENT_BINARY_DIR}/consumer-work)
set_tests_properties(ConsumerFindsInstalledPbn PROPERTIES LABELS install TIMEOUT 300)

pbn_add_test(curvature_fit pbn::sensing)
pbn_add_test(peak_assignment pbn::sensing)
pbn_add_test(shape_memory pbn::sensing)
pbn_add_test(sensing_pipeline ALLOC_COUNTER pbn::sim)
pbn_add_test(curvature_feedback ALLOC_COUNTER pbn::sensing)
pbn_add_test(no_go ALLOC_COUNTER pbn::safety)

pbn_add_test(scenario pbn::sim)
pbn_add_test(simulator pbn::sim)

# ---- the bench, end to end: two processes over real sockets (test/e2e/bench_e2e.py) ----
set(PBN_E2E_CASES table2 gain-high gain-low datagram-loss malformed-burst interrogator-gap drive-fault heartbeat-loss interrogator-silence bus-off
                   controller-freeze hyperion illumisense hyperion-drop illumisense-malformed hyperion-silence drive-fault-reset
                   retract-rerun moving-target)
set(port 28000)
foreach(case ${PBN_E2E_CASES})
  add_test(NAME Bench.EndToEnd.${case}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e/bench_e2e.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} ${case} ${port}
                   ${CMAKE_CURRENT_BINARY_DIR}/e2e/${case})
  # Serial: at 5x time scale a 30 ms stall of either process is 150 ms of physical time.
  set_tests_properties(Bench.EndToEnd.${case} PROPERTIES LABELS e2e TIMEOUT 400 RUN_SERIAL TRUE)
  math(EXPR port "${port} + 10")
endforeach()

# The harness's rule for host stalls (a failed run is re-run only when a loop stalled).
# --sense-only against the virtual bench's ILLumiSense stream: no CAN, the shape streamed.
add_test(NAME Bench.EndToEnd.sense-only
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e/sense_only_e2e.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} 28400
                 ${CMAKE_CURRENT_BINARY_DIR}/e2e/sense-only)
set_tests_properties(Bench.EndToEnd.sense-only PROPERTIES LABELS e2e TIMEOUT 200 RUN_SERIAL TRUE)
# --drives-only with the operator at the console: homing, jogs (one refused), stop, released.
add_test(NAME Bench.EndToEnd.drives-only
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e/drives_only_e2e.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} 28410
                 ${CMAKE_CURRENT_BINARY_DIR}/e2e/drives-only)
set_tests_properties(Bench.EndToEnd.drives-only PROPERTIES LABELS e2e TIMEOUT 200 RUN_SERIAL TRUE)
# pbn-igtl between real processes, live beside a short bench run and on that run's log replayed by
# lcm-logplayer, with a client built from the OpenIGTLink library (igtl_probe) that checks what it
# receives against the log and sends a target that must come back through PBN_TARGET.
add_executable(igtl_probe igtl_probe.cpp)
target_link_libraries(igtl_probe PRIVATE pbn::igtl pbn_lcmtypes pbn_warnings)
add_test(NAME Bench.EndToEnd.igtl
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e/igtl_e2e.py ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR} 28420
                 ${CMAKE_CURRENT_BINARY_DIR}/e2e/igtl)
set_tests_properties(Bench.EndToEnd.igtl PROPERTIES LABELS e2e TIMEOUT 300 RUN_SERIAL TRUE)
# scripts/igtl_client.py, the OpenIGTLink client written from the specification, on hand-made messages.
add_test(NAME Igtl.SpecificationClientDecodesTheLayoutsAndRefusesBadCrcsAndSizes
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_igtl_client.py)
# pbn-igtl under load: 8 library clients, shapes at 100 Hz for 60 s, no message older than 50 ms,
# no growth of its memory (test/e2e/igtl_load.py).
add_executable(igtl_load igtl_load.cpp)
target_link_libraries(igtl_load PRIVATE pbn::igtl pbn_lcmtypes pbn_warnings Threads::Threads)
add_test(NAME Bench.EndToEnd.igtl-load
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e/igtl_load.py ${PROJECT_BINARY_DIR} 28430
                 ${CMAKE_CURRENT_BINARY_DIR}/e2e/igtl-load)
set_tests_properties(Bench.EndToEnd.igtl-load PROPERTIES LABELS e2e TIMEOUT 200 RUN_SERIAL TRUE)
add_test(NAME Bench.E2eHarness.RetriesOnlyRunsThatFailedDuringAHostStall COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/e2e/test_harness.py)
set_tests_properties(Bench.E2eHarness.RetriesOnlyRunsThatFailedDuringAHostStall PROPERTIES LABELS unit)
# pbn-controller --check: every shipped configuration is valid (exit 0, no bus touched); a file
# with units too coarse for 1 count per mm exits 2 and names the keys.
file(GLOB pbn_shipped_configs ${PROJECT_SOURCE_DIR}/config/*.toml)
foreach(config ${pbn_shipped_configs})
  get_filename_component(config_name ${config} NAME_WE)
  add_test(NAME Controller.Check.${config_name} COMMAND pbn-controller --check --config ${config})
  set_tests_properties(Controller.Check.${config_name} PROPERTIES LABELS unit)
endforeach()
add_test(NAME Controller.Check.BrokenUnits
         COMMAND sh -c "out=$(\"$1\" --check --config \"$2\" 2>&1); rc=$?; echo \"$out\"; [ $rc -eq 2 ] && echo \"$out\" | grep -q 'drives.encoder_counts_per_turn'"
                 check $<TARGET_FILE:pbn-controller> ${PROJECT_SOURCE_DIR}/test/data/broken-units.toml)
set_tests_properties(Controller.Check.BrokenUnits PROPERTIES LABELS unit)

pbn_add_test(canopen pbn::bench)
pbn_add_test(interrogator pbn::bench)
pbn_add_test(interrogator_streams ALLOC_COUNTER pbn::drivers)
pbn_add_test(rt pbn::bench)
pbn_add_test(deferred_text ALLOC_COUNTER pbn::drivers)
pbn_add_test(bench_controller ALLOC_COUNTER pbn::virtual_bench)
pbn_add_test(bench_parts ALLOC_COUNTER pbn::bench)
target_link_libraries(test_bench_parts PRIVATE pbn_lcmtypes)

# SocketCAN on a real vcan0: this kernel has no AF_CAN, so the test binary runs in a small VM
# (../shared/tools/run-in-vcan-vm.sh) with candump, the two bench programs and their files.
pbn_add_test(socketcan pbn::bench)
# The runner: $PBN_VCAN_VM, else ../shared/tools beside the checkout, else this workplace's /work/shared.
set(vcan_vm "$ENV{PBN_VCAN_VM}")
foreach(candidate "${PROJECT_SOURCE_DIR}/../shared/tools/run-in-vcan-vm.sh" "/work/shared/tools/run-in-vcan-vm.sh")
  if(NOT vcan_vm AND EXISTS ${candidate})
    set(vcan_vm ${candidate})
  endif()
endforeach()
set(PBN_VCAN_VM "${vcan_vm}" CACHE FILEPATH "the vcan VM runner")
# CANopenNode's demo device (an independent CANopen stack, ../shared/vendor/README.md), built in
# a copy in the build tree: four of them on vcan0 are the peers of the interoperability test.
set(canopenlinux "$ENV{PBN_CANOPENLINUX}")
foreach(candidate "${PROJECT_SOURCE_DIR}/../shared/vendor/CANopenLinux" "/work/shared/vendor/CANopenLinux")
  if(NOT canopenlinux AND EXISTS ${candidate}/Makefile)
    set(canopenlinux ${candidate})
  endif()
endforeach()
set(PBN_CANOPENLINUX "${canopenlinux}" CACHE PATH "CANopenNode/CANopenLinux sources (the demo device)")
set(canopend_args)
if(PBN_CANOPENLINUX AND EXISTS ${PBN_CANOPENLINUX}/Makefile)
  set(cono ${PROJECT_BINARY_DIR}/canopennode)
  add_custom_command(OUTPUT ${cono}/canopend
                     COMMAND ${CMAKE_COMMAND} -E rm -rf ${cono}
                     COMMAND ${CMAKE_COMMAND} -E copy_directory ${PBN_CANOPENLINUX} ${cono}
                     COMMAND make -s -C ${cono} "CFLAGS=-Wall -g -DCO_SINGLE_THREAD -DCO_CONFIG_STORAGE=0 -I. -ICANopenNode -ICANopenNode/example"
                     COMMENT "CANopenNode's demo device (canopend) for the interoperability test" VERBATIM)
  add_custom_target(canopend ALL DEPENDS ${cono}/canopend)
  set(canopend_args -x ${cono}/canopend -e PBN_CANOPEND=${cono}/canopend)
  # pbn's CiA 402 test device (test/cia402_device): CANopenNode with CANopenLinux's main, the
  # example's DS301 dictionary plus the drive profile, and an EPOS4-like application. Plain C as
  # the stack is; built without the sanitizer stages' flags (it is a peer, not pbn's code).
  enable_language(C)
  set(co ${PBN_CANOPENLINUX})
  add_executable(pbn-cia402-device
    cia402_device/OD.c cia402_device/cia402_app.c
    ${co}/CO_driver.c ${co}/CO_error.c ${co}/CO_epoll_interface.c ${co}/CO_storageLinux.c ${co}/CO_main_basic.c
    ${co}/CANopenNode/301/CO_ODinterface.c ${co}/CANopenNode/301/CO_NMT_Heartbeat.c ${co}/CANopenNode/301/CO_HBconsumer.c
    ${co}/CANopenNode/301/CO_Emergency.c ${co}/CANopenNode/301/CO_SDOserver.c ${co}/CANopenNode/301/CO_SDOclient.c
    ${co}/CANopenNode/301/CO_TIME.c ${co}/CANopenNode/301/CO_SYNC.c ${co}/CANopenNode/301/CO_PDO.c
    ${co}/CANopenNode/301/crc16-ccitt.c ${co}/CANopenNode/301/CO_fifo.c ${co}/CANopenNode/303/CO_LEDs.c
    ${co}/CANopenNode/304/CO_GFC.c ${co}/CANopenNode/304/CO_SRDO.c ${co}/CANopenNode/305/CO_LSSslave.c
    ${co}/CANopenNode/305/CO_LSSmaster.c ${co}/CANopenNode/309/CO_gateway_ascii.c ${co}/CANopenNode/storage/CO_storage.c
    ${co}/CANopenNode/extra/CO_trace.c ${co}/CANopenNode/CANopen.c)
  target_include_directories(pbn-cia402-device BEFORE PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/cia402_device ${co} ${co}/CANopenNode)
  # A drive waits in pre-operational for the master's NMT start (no CO_NMT_STARTUP_TO_OPERATIONAL);
  # a communication error (the master's heartbeat lost) sends it to pre-operational, a drive fault
  # (error register bit 0) does not: the CiA 402 state machine handles that, as on an EPOS4.
  target_compile_definitions(pbn-cia402-device PRIVATE CO_SINGLE_THREAD CO_CONFIG_STORAGE=0 CO_USE_APPLICATION
                             "NMT_CONTROL=(CO_NMT_ERR_ON_ERR_REG|CO_ERR_REG_COMMUNICATION)")
  target_link_libraries(pbn-cia402-device PRIVATE m)
  set_target_properties(pbn-cia402-device PROPERTIES COMPILE_OPTIONS "-Wall" LINK_OPTIONS "" C_STANDARD 99 C_EXTENSIONS ON)
  list(APPEND canopend_args -x $<TARGET_FILE:pbn-cia402-device> -e PBN_CIA402_DEVICE=$<TARGET_FILE:pbn-cia402-device>
       -x ${CMAKE_CURRENT_SOURCE_DIR}/data/cia402-canopennode.toml -e PBN_CIA402_CONFIG=${CMAKE_CURRENT_SOURCE_DIR}/data/cia402-canopennode.toml)
else()
  message(STATUS "pbn: CANopenLinux sources not found (PBN_CANOPENLINUX); the CANopenNode interoperability test skips")
endif()
if(PBN_VCAN_VM AND EXISTS ${PBN_VCAN_VM})
  add_test(NAME SocketCan.InVcanVm
           COMMAND ${PBN_VCAN_VM} -x /usr/bin/candump -x ${PROJECT_BINARY_DIR}/apps/pbn-controller
                   -x ${PROJECT_BINARY_DIR}/apps/pbn-virtual-bench -x ${PROJECT_SOURCE_DIR}/config -x ${PROJECT_SOURCE_DIR}/scenarios
                   ${canopend_args}
                   -e PBN_APPS=${PROJECT_BINARY_DIR}/apps -e PBN_VCAN_CONFIG=${PROJECT_SOURCE_DIR}/config/vcan-bench.toml
                   $<TARGET_FILE:test_socketcan>)
  # Two guest CPUs: the controller and the virtual bench each need one at 1 kHz. With QEMU's
  # default single CPU the two time-share it and a wake-up of either runs 10 ms late at times
  # (the following-error faults this caused came from the virtual bench standing its motors
  # still over skipped periods, fixed in f47b90f; long stalls still trip the feedback
  # supervision, and the test then runs again). VCANVM_SMP set when configuring wins.
  if(NOT DEFINED ENV{VCANVM_SMP})
    set(pbn_vcan_smp 2)
  else()
    set(pbn_vcan_smp $ENV{VCANVM_SMP})
  endif()
  set_tests_properties(SocketCan.InVcanVm PROPERTIES LABELS vcan TIMEOUT 900 RUN_SERIAL TRUE ENVIRONMENT "VCANVM_SMP=${pbn_vcan_smp}")
else()
  message(STATUS "pbn: ${PBN_VCAN_VM} not found; the SocketCAN tests run only where vcan0 exists")
endif()
pbn_add_test(fuzz_regressions pbn::bench)

# A short seeded fault campaign on every change (scripts/fault_campaign.py; the README's figure is
# the 12-run campaign): random faults over random impairments, each ending in the safe state.
add_test(NAME Bench.FaultCampaign
         COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/scripts/fault_campaign.py --runs 4 --seed 11 --build ${PROJECT_BINARY_DIR}
                 --out ${CMAKE_CURRENT_BINARY_DIR}/fault-campaign --port 28500)
set_tests_properties(Bench.FaultCampaign PROPERTIES LABELS e2e TIMEOUT 600 RUN_SERIAL TRUE)
