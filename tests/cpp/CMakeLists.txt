# C++ unit tests. GoogleTest is compiled from the sources Debian's libgtest-dev ships, so the same
# lines build it for the host and for the aarch64 target (run there under qemu by ctest).
set(STEREONAV_GTEST_SOURCE_DIR /usr/src/googletest CACHE PATH "GoogleTest sources")
if(NOT TARGET gtest)
  set(INSTALL_GTEST OFF CACHE BOOL "" FORCE)
  set(BUILD_GMOCK OFF CACHE BOOL "" FORCE)
  add_subdirectory(${STEREONAV_GTEST_SOURCE_DIR} ${CMAKE_BINARY_DIR}/googletest EXCLUDE_FROM_ALL)
endif()
include(GoogleTest)

add_executable(stereonav_tests
  test_mrp.cpp
  test_prng.cpp
  test_triangulation.cpp
  test_measurement_model.cpp
)
target_link_libraries(stereonav_tests PRIVATE stereonav_core gtest gtest_main)
target_compile_options(stereonav_tests PRIVATE -Wall -Wextra)
gtest_discover_tests(stereonav_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120)
