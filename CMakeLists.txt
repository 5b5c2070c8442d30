# stereonav: one build for the flight core, the image front-end, the flight executable, the C++
# tests and the Python module. Host, aarch64 Linux (qemu) and Cortex-M7 (bare metal) builds all
# come from this file; see cmake/toolchains/.
cmake_minimum_required(VERSION 3.18)
project(stereonav VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

# STEREONAV_BARE_METAL is set by the Cortex-M7 toolchain file.
option(STEREONAV_BARE_METAL "Bare-metal build: Eigen-only core and a link test" OFF)
option(STEREONAV_BUILD_TESTS "C++ unit tests (GoogleTest, ctest)" ON)
option(STEREONAV_BUILD_PYTHON "pybind11 module stereonav.flight" OFF)
# The OpenCV front-end is on for host builds. Off when cross-compiling: Debian's arm64 OpenCV
# (libopencv-dev:arm64) is not installable without a multiarch sysroot, so the aarch64 build is
# the Eigen core only (docs/frontend.md); always off for Cortex-M7 (bare metal, below).
if(CMAKE_CROSSCOMPILING)
  set(STEREONAV_VISION_DEFAULT OFF)
else()
  set(STEREONAV_VISION_DEFAULT ON)
endif()
option(STEREONAV_BUILD_VISION "OpenCV image front-end (flight/vision)" ${STEREONAV_VISION_DEFAULT})
option(STEREONAV_BUILD_APP "stereonav-fsw flight executable" ON)
option(STEREONAV_WARNINGS_AS_ERRORS "Treat warnings as errors" OFF)

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(StereonavEigen)
include(StereonavSanitizers)

if(STEREONAV_BARE_METAL)
  set(STEREONAV_BUILD_TESTS OFF CACHE BOOL "" FORCE)
  set(STEREONAV_BUILD_PYTHON OFF CACHE BOOL "" FORCE)
  set(STEREONAV_BUILD_VISION OFF CACHE BOOL "" FORCE)
  set(STEREONAV_BUILD_APP OFF CACHE BOOL "" FORCE)
endif()

add_subdirectory(flight)

if(STEREONAV_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests/cpp)
endif()

if(STEREONAV_BUILD_FUZZ)
  enable_testing()
  add_subdirectory(tests/fuzz)
endif()

if(STEREONAV_BUILD_PYTHON)
  add_subdirectory(bindings)
endif()

option(STEREONAV_BUILD_BENCH "Instruction-count benchmark drivers (tools/bench)" ON)
if(STEREONAV_BUILD_BENCH AND NOT STEREONAV_BARE_METAL AND NOT SKBUILD AND NOT STEREONAV_SANITIZE)
  add_subdirectory(tools/bench)
endif()
