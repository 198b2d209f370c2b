# libFuzzer targets for the input readers (issue 7). A separate CMake project, configured only
# with clang (libFuzzer: Debian packages clang libclang-rt-14-dev):
#   cmake -S tests/fuzz -B build/fuzz -DCMAKE_CXX_COMPILER=clang++ && cmake --build build/fuzz
# or simply tests/fuzz/run_fuzzers.sh SECONDS (configure, build, run each target).
cmake_minimum_required(VERSION 3.25)
project(granular_fuzz LANGUAGES CXX)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "granular fuzzers need clang (libFuzzer): configure with -DCMAKE_CXX_COMPILER=clang++ "
                      "(apt-get install clang libclang-rt-14-dev)")
endif()
set(GRANULAR_USE_OPENMP OFF CACHE BOOL "" FORCE)
add_subdirectory(${CMAKE_CURRENT_SOURCE_DIR}/../.. granular EXCLUDE_FROM_ALL)

foreach(name state_reader fields_csv)
  add_executable(fuzz_${name} fuzz_${name}.cpp)
  target_link_libraries(fuzz_${name} PRIVATE granular::granular)
  target_compile_options(fuzz_${name} PRIVATE -g -O1 -fsanitize=fuzzer,address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer,address,undefined)
endforeach()
