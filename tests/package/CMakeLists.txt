# A user project: finds the installed package (or adds the source tree) and builds a program
# whose only include is <granular/chute.hpp>.
cmake_minimum_required(VERSION 3.25)
project(granular_consumer LANGUAGES CXX)
option(USE_SUBDIRECTORY "use add_subdirectory instead of find_package" OFF)
if(USE_SUBDIRECTORY)
  add_subdirectory(${GRANULAR_SOURCE} granular EXCLUDE_FROM_ALL)
else()
  find_package(granular 0.1 REQUIRED)
endif()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE granular::granular)
