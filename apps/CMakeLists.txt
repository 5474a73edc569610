add_executable(pbn-demo pbn_demo.cpp)
target_link_libraries(pbn-demo PRIVATE pbn::sim pbn_warnings)

find_package(benchmark REQUIRED)
add_executable(pbn-bench pbn_bench.cpp)
target_link_libraries(pbn-bench PRIVATE pbn::sim pbn::sensing benchmark::benchmark pbn_warnings)

add_executable(pbn-sensing-study pbn_sensing_study.cpp)
target_link_libraries(pbn-sensing-study PRIVATE pbn::sim Threads::Threads pbn_warnings)

add_executable(pbn-sim pbn_sim.cpp)
target_link_libraries(pbn-sim PRIVATE pbn::sim Threads::Threads pbn_warnings)

add_executable(pbn-controller pbn_controller.cpp)
target_link_libraries(pbn-controller PRIVATE pbn::bench pbn_warnings)

add_executable(pbn-virtual-bench pbn_virtual_bench.cpp)
target_link_libraries(pbn-virtual-bench PRIVATE pbn::virtual_bench pbn_warnings)

add_executable(pbn-igtl pbn_igtl.cpp)
target_link_libraries(pbn-igtl PRIVATE pbn::igtl pbn_lcmtypes pbn_warnings)
