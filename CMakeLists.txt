cmake_minimum_required(VERSION 3.16)
project(pbn VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Path-following control for programmable bevel-tip steerable needles with FBG shape sensing")

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(PBN_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(PBN_BUILD_TESTS "Build the unit tests" ON)
option(PBN_BUILD_APPS "Build the applications and pbn-bench" ON)
set(PBN_SANITIZE "" CACHE STRING "Build everything with these sanitizers, e.g. address,undefined or thread (CI stages)")
option(PBN_FUZZ "Build the libFuzzer targets in fuzz/ (clang; instruments pbn's libraries)" OFF)

if(PBN_SANITIZE)
  add_compile_options(-fsanitize=${PBN_SANITIZE} -fno-omit-frame-pointer -fno-sanitize-recover=all -g)
  add_link_options(-fsanitize=${PBN_SANITIZE})
endif()
if(PBN_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "PBN_FUZZ needs clang: CXX=clang++ cmake -DPBN_FUZZ=ON ...")
  endif()
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=address,undefined)
endif()

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

find_package(Eigen3 3.4 REQUIRED CONFIG)
find_package(NLopt 2.7 REQUIRED CONFIG)
find_package(Threads REQUIRED)
find_package(tomlplusplus 3 REQUIRED CONFIG)

# Warnings for pbn's own targets only (no global flag edits).
add_library(pbn_warnings INTERFACE)
target_compile_options(pbn_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${PBN_WERROR}>:-Werror>)

# pbn_add_library(NAME SOURCES... [DEPS ...]) -> target pbn_NAME, alias pbn::NAME, exported.
function(pbn_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(pbn_${name} ${ARG_SOURCES})
  add_library(pbn::${name} ALIAS pbn_${name})
  set_target_properties(pbn_${name} PROPERTIES EXPORT_NAME ${name} POSITION_INDEPENDENT_CODE ON)
  target_compile_features(pbn_${name} PUBLIC cxx_std_17)
  target_include_directories(pbn_${name} PUBLIC
    $<BUILD_INTERFACE:${PROJECT_SOURCE_DIR}/include>
    $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
  target_link_libraries(pbn_${name} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS} $<BUILD_INTERFACE:pbn_warnings>)
  set_property(GLOBAL APPEND PROPERTY PBN_EXPORTED_TARGETS pbn_${name})
endfunction()

add_subdirectory(src)

if(PBN_BUILD_APPS)
  add_subdirectory(apps)
endif()

if(PBN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(test)
endif()

if(PBN_FUZZ)
  add_subdirectory(fuzz)
endif()

# What the ThreadSanitizer stage builds (scripts/pbn sanitize), as one target so that make builds
# it in parallel: the threads live in the executive, the ring, the telemetry and the bench.
if(PBN_BUILD_TESTS AND PBN_BUILD_APPS)
  add_custom_target(pbn_thread_checked DEPENDS test_rt test_canopen test_bench_controller test_bench_parts test_interrogator_streams pbn-controller pbn-virtual-bench)
endif()

# ---- install + export: find_package(pbn) in a downstream project ----
install(DIRECTORY include/pbn DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
get_property(PBN_EXPORTED_TARGETS GLOBAL PROPERTY PBN_EXPORTED_TARGETS)
install(TARGETS ${PBN_EXPORTED_TARGETS} EXPORT pbnTargets
        ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(EXPORT pbnTargets NAMESPACE pbn:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbn)
configure_package_config_file(cmake/pbnConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/pbnConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbn)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/pbnConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/pbnConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/pbnConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/pbn)
