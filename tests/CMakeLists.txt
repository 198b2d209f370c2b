# Every tests/test_*.cpp is one Catch2 executable; test cases are discovered by CTest.
find_package(Catch2 2 QUIET)
if(NOT Catch2_FOUND)
  message(FATAL_ERROR "granular: Catch2 v2 not found. Install the Debian package: apt-get install catch2")
endif()
include(Catch)

add_library(granular_catch_main OBJECT catch_main.cpp)
target_link_libraries(granular_catch_main PRIVATE Catch2::Catch2)

file(GLOB granular_test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(src IN LISTS granular_test_sources)
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src} $<TARGET_OBJECTS:granular_catch_main>)
  target_link_libraries(${name} PRIVATE granular::granular granular_warnings Catch2::Catch2)
  target_compile_definitions(${name} PRIVATE
    GRANULAR_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
    GRANULAR_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    GRANULAR_BINARY_DIR="${PROJECT_BINARY_DIR}"
    GRANULAR_HAVE_EXAMPLES=$<BOOL:${GRANULAR_BUILD_EXAMPLES}>
    GRANULAR_HAVE_BENCHMARKS=$<BOOL:${GRANULAR_BUILD_BENCHMARKS}>)
  catch_discover_tests(${name} TEST_PREFIX "${name}:" PROPERTIES TIMEOUT 600)
endforeach()

# test_simulator is three translation units, so that its compile (the longest of the suite,
# several minutes with the sanitizers) splits over two cores: tests/parts/ is not globbed.
target_sources(test_simulator PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/parts/simulator_threads.cpp
                                      ${CMAKE_CURRENT_SOURCE_DIR}/parts/simulator_policies.cpp)

# The threaded pass with a team smaller than its chunks (OMP_THREAD_LIMIT=1: one thread does
# every chunk, and a step that begins ahead begins every chunk before the pairs): the thread
# tests must give the same bits.
add_test(NAME "test_simulator:[threads] with OMP_THREAD_LIMIT=1" COMMAND test_simulator "[threads]")
set_tests_properties("test_simulator:[threads] with OMP_THREAD_LIMIT=1" PROPERTIES ENVIRONMENT OMP_THREAD_LIMIT=1 TIMEOUT 600)

# The CMake package: install into a scratch prefix, then build a consumer with find_package,
# and another with add_subdirectory. The consumer includes only <granular/chute.hpp>.
set(pkg_dir ${CMAKE_CURRENT_BINARY_DIR}/package_test)
add_test(NAME package:find_package
  COMMAND ${CMAKE_COMMAND} -E env --unset=MAKEFLAGS sh -c
    "${CMAKE_COMMAND} --install '${PROJECT_BINARY_DIR}' --prefix '${pkg_dir}/prefix' > /dev/null && \
     ${CMAKE_COMMAND} -S '${CMAKE_CURRENT_SOURCE_DIR}/package' -B '${pkg_dir}/find' -DCMAKE_PREFIX_PATH='${pkg_dir}/prefix' > /dev/null && \
     ${CMAKE_COMMAND} --build '${pkg_dir}/find' && '${pkg_dir}/find/consumer'")
add_test(NAME package:add_subdirectory
  COMMAND sh -c
    "${CMAKE_COMMAND} -S '${CMAKE_CURRENT_SOURCE_DIR}/package' -B '${pkg_dir}/subdir' -DUSE_SUBDIRECTORY=ON -DGRANULAR_SOURCE='${PROJECT_SOURCE_DIR}' > /dev/null && \
     ${CMAKE_COMMAND} --build '${pkg_dir}/subdir' && '${pkg_dir}/subdir/consumer'")
set_tests_properties(package:find_package package:add_subdirectory PROPERTIES TIMEOUT 300)

# Every public header compiled on its own (one translation unit per header: each must be
# self-contained) with the project warnings; the `werror` preset builds only this target,
# with -Werror:  cmake --preset werror && cmake --build --preset werror -j2
file(GLOB_RECURSE granular_headers CONFIGURE_DEPENDS RELATIVE ${PROJECT_SOURCE_DIR}/include
     ${PROJECT_SOURCE_DIR}/include/granular/*.hpp)
list(SORT granular_headers)
set(granular_header_tus)
foreach(h IN LISTS granular_headers)
  string(MAKE_C_IDENTIFIER ${h} tu)
  set(tu ${CMAKE_CURRENT_BINARY_DIR}/all_headers/${tu}.cpp)
  file(CONFIGURE OUTPUT ${tu} CONTENT "#include <${h}>\n")
  list(APPEND granular_header_tus ${tu})
endforeach()
add_library(granular_all_headers OBJECT EXCLUDE_FROM_ALL ${granular_header_tus})
target_link_libraries(granular_all_headers PRIVATE granular::granular granular_warnings)
