# Every examples/<name>/ with a CMakeLists.txt is one example program.
find_package(CLI11 CONFIG QUIET)
if(NOT CLI11_FOUND)
  message(FATAL_ERROR "granular: CLI11 not found (the example programs parse their options with it). "
                      "Install the Debian package: apt-get install libcli11-dev")
endif()
find_package(Threads REQUIRED)

# granular_add_program(<target> <source>...): a command-line program of the project, linked to
# the library and CLI11, with the scripts folder compiled in, installed to bin/.
function(granular_add_program target)
  add_executable(${target} ${ARGN})
  target_link_libraries(${target} PRIVATE granular::granular granular_warnings CLI11::CLI11 Threads::Threads)
  target_compile_definitions(${target} PRIVATE GRANULAR_SCRIPTS_DIR="${PROJECT_SOURCE_DIR}/scripts")
  install(TARGETS ${target} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endfunction()

file(GLOB granular_example_dirs LIST_DIRECTORIES true CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*)
foreach(dir IN LISTS granular_example_dirs)
  if(IS_DIRECTORY ${dir} AND EXISTS ${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
