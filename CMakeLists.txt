cmake_minimum_required(VERSION 3.25)
project(granular VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "Header-only policy-based DEM library for granular chute flows")

include(GNUInstallDirs)
include(CMakePackageConfigHelpers)

set(GRANULAR_IS_TOP_LEVEL ${PROJECT_IS_TOP_LEVEL})
option(GRANULAR_BUILD_TESTS "Build the Catch2 test suite" ${GRANULAR_IS_TOP_LEVEL})
option(GRANULAR_BUILD_EXAMPLES "Build the example programs" ${GRANULAR_IS_TOP_LEVEL})
option(GRANULAR_BUILD_BENCHMARKS "Build the benchmarks (needs libbenchmark-dev)" ${GRANULAR_IS_TOP_LEVEL})
option(GRANULAR_USE_OPENMP "Use OpenMP threading in the simulator when available" ON)
option(GRANULAR_WERROR "Treat warnings as errors in project targets" OFF)

# ---- dependencies (Debian packages named in every failure message) ----
find_package(Eigen3 3.3 NO_MODULE QUIET)
if(NOT Eigen3_FOUND)
  message(FATAL_ERROR "granular: Eigen3 not found. Install the Debian package: apt-get install libeigen3-dev")
endif()
find_package(fmt QUIET)
if(NOT fmt_FOUND)
  message(FATAL_ERROR "granular: fmt not found. Install the Debian package: apt-get install libfmt-dev")
endif()
if(GRANULAR_USE_OPENMP)
  find_package(OpenMP QUIET COMPONENTS CXX)
endif()

# ---- the library: INTERFACE, header only ----
add_library(granular INTERFACE)
add_library(granular::granular ALIAS granular)
target_compile_features(granular INTERFACE cxx_std_20)
target_include_directories(granular INTERFACE
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_link_libraries(granular INTERFACE Eigen3::Eigen fmt::fmt)
# Reproducibility: no fused multiply-add contraction, so the result of a force sum does not
# depend on how the compiler inlined it (the serial and threaded pair loops, and builds with
# and without -march=native on FMA hardware, then give bit-identical trajectories).
target_compile_options(granular INTERFACE $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-ffp-contract=off>)
# No trapping math (clang's default; GCC's default is -ftrapping-math): floating-point
# operations are assumed not to trap, which changes no result (rounding, NaN and signed zeros
# are kept) but lets GCC if-convert the selects of the fused per-grain passes (wrap into the
# period, minimum image) without AVX-512 masks. On an AVX2 machine (AMD Zen 3) those loops
# were left scalar without it: the begin pass took 206 us per step instead of 88 (docs/performance.md).
target_compile_options(granular INTERFACE $<$<COMPILE_LANG_AND_ID:CXX,GNU>:-fno-trapping-math>)
# '#pragma omp simd' reductions in the per-particle checks vectorise even without OpenMP threads
target_compile_options(granular INTERFACE $<$<COMPILE_LANG_AND_ID:CXX,GNU,Clang>:-fopenmp-simd>)
if(OpenMP_CXX_FOUND)
  target_link_libraries(granular INTERFACE OpenMP::OpenMP_CXX)
endif()

# warnings for the project's own targets
add_library(granular_warnings INTERFACE)
target_compile_options(granular_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${GRANULAR_WERROR}>:-Werror>)

# ---- install + package config ----
install(DIRECTORY include/granular DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
install(TARGETS granular EXPORT granularTargets)
install(EXPORT granularTargets NAMESPACE granular:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/granular)
configure_package_config_file(cmake/granularConfig.cmake.in
  ${CMAKE_CURRENT_BINARY_DIR}/granularConfig.cmake
  INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/granular)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/granularConfigVersion.cmake
  COMPATIBILITY SameMinorVersion ARCH_INDEPENDENT)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/granularConfig.cmake
              ${CMAKE_CURRENT_BINARY_DIR}/granularConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/granular)

if(GRANULAR_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(GRANULAR_BUILD_EXAMPLES)
  add_subdirectory(examples)
endif()
if(GRANULAR_BUILD_BENCHMARKS)
  add_subdirectory(benchmarks)
endif()
