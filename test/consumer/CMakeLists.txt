# A downstream project: proves that an installed pbn is found and linked with find_package.
cmake_minimum_required(VERSION 3.16)
project(pbn_consumer LANGUAGES CXX)
find_package(pbn 0.1 REQUIRED CONFIG)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE pbn::core)
