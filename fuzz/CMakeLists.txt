# libFuzzer targets (scripts/fuzz.sh builds them with clang in build-fuzz and runs each for a
# bounded time on its seed corpus in fuzz/corpus/<name>; crashes go to build-fuzz/crashes).
foreach(name datagram canopen config lcm_log streams)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE pbn::bench)
  target_compile_definitions(fuzz_${name} PRIVATE PBN_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
endforeach()
