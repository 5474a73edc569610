add_executable(pbn-demo pbn_demo.cpp)
target_link_libraries(pbn-demo PRIVATE pbn::sim pbn_warnings)
