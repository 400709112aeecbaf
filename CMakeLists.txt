cmake_minimum_required(VERSION 3.25)
project(softgait VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

option(SOFTGAIT_BUILD_TESTS "Build the test suite" ON)
option(SOFTGAIT_BUILD_AUTHOR "Build softgait-author (tools/)" ON)
option(SOFTGAIT_BUILD_EVOLVER "Build softgait-evolve (evolver/)" ON)
option(SOFTGAIT_BUILD_PYTHON "Build the Python module (python/; needs the evolver)" ON)
option(SOFTGAIT_WERROR "Treat warnings in our own code as errors" OFF)
option(SOFTGAIT_FUZZ "Build the libFuzzer harnesses in tests/fuzz (needs clang)" OFF)
set(SOFTGAIT_SANITIZE "" CACHE STRING "Sanitizers for all targets, e.g. address,undefined (docs/reliability.md)")
include(cmake/sanitize.cmake)
if(NOT SOFTGAIT_BUILD_EVOLVER)
  set(SOFTGAIT_BUILD_PYTHON OFF)
endif()
# Every library is position-independent, so the Python module (a shared object) can link them and
# the programs and the module run the same code.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)

# Every design-card dependency is found here, so a missing package fails at configure time.
include(cmake/dependencies.cmake)
include(cmake/commit.cmake)
include(GNUInstallDirs)

add_library(softgait_warnings INTERFACE)
target_compile_options(softgait_warnings INTERFACE -Wall -Wextra -Wpedantic $<$<BOOL:${SOFTGAIT_WERROR}>:-Werror>)

add_subdirectory(shared)
if(SOFTGAIT_BUILD_AUTHOR)
  add_subdirectory(tools)
endif()
if(SOFTGAIT_BUILD_EVOLVER)
  add_subdirectory(evolver)
endif()

if(SOFTGAIT_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
# After tests/, so the module's pytest suite is registered with CTest.
if(SOFTGAIT_BUILD_PYTHON)
  add_subdirectory(python)
endif()
include(cmake/install.cmake)
if(SOFTGAIT_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
