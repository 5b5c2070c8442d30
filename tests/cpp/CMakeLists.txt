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
  test_differential_evolution.cpp
  test_motion_estimator.cpp
  test_motion_tracker.cpp
  test_fuzz_regressions.cpp
  test_bad_input_catalogue.cpp
  test_bad_input_packets.cpp  # issue 10: the packet-interface cases of the catalogue
  test_bad_input_filter_mono.cpp  # issue 10: the filter (paper 002) and mono pose (paper 001) cases
  test_cost_bounds.cpp  # issue 10: the worst-case cost bounds (min_inlier_ratio, max_points)
  test_cycles.cpp
  test_packets.cpp   # issue 9: packet codec and framer
  test_pipeline.cpp  # issue 9: the stereonav-fsw pipeline
  test_pipeline_mono.cpp  # issue 9: the MONO_POSE mode of the pipeline
  test_pipeline_filter.cpp  # issue 9: the FILTER mode of the pipeline
  test_mono_pose.cpp
  test_relative_nav_filter.cpp
  test_relative_nav_models.cpp  # issue 7: disparity-space step 2, nonlinear mean
  test_profile_refinement.cpp  # issue 3: the fast method's profile refinement
  test_rigidity.cpp  # issue 3: the rigidity pre-test of the fast method's samples
  test_lanes.cpp  # issue 3: the two-lane kernels of the estimator's per-point passes
)
target_include_directories(stereonav_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(stereonav_tests PRIVATE stereonav_core gtest gtest_main)
target_compile_options(stereonav_tests PRIVATE -Wall -Wextra)
gtest_discover_tests(stereonav_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120)

# The no-heap proof: the core recompiled with asserts on and EIGEN_RUNTIME_NO_MALLOC, linked with
# counting malloc/new hooks (glibc targets: host and aarch64).
if(CMAKE_SYSTEM_NAME STREQUAL "Linux" AND NOT STEREONAV_SANITIZE)  # ASan owns malloc there
  add_executable(stereonav_noalloc_test noalloc/noalloc_main.cpp ${STEREONAV_CORE_SOURCES_ABS})
  # (source properties are per directory: the core's no-contraction file, as flight/ compiles it)
  set_source_files_properties(${STEREONAV_NO_CONTRACT_SOURCES_ABS} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
  target_include_directories(stereonav_noalloc_test PRIVATE ${PROJECT_SOURCE_DIR}/flight/include
                             ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(stereonav_noalloc_test PRIVATE stereonav_eigen)
  target_compile_definitions(stereonav_noalloc_test PRIVATE EIGEN_RUNTIME_NO_MALLOC)
  target_compile_options(stereonav_noalloc_test PRIVATE -UNDEBUG -O1 -fno-exceptions)
  add_test(NAME NoHeapAfterInit.Sequence2000 COMMAND stereonav_noalloc_test)
endif()

# --- Image front-end (flight/vision): unit tests and the per-call heap-allocation count ----------
if(TARGET stereonav_vision)
  add_executable(stereonav_vision_tests vision/test_front_end.cpp)
  target_link_libraries(stereonav_vision_tests PRIVATE stereonav_vision gtest gtest_main)
  target_compile_options(stereonav_vision_tests PRIVATE -Wall -Wextra)
  gtest_discover_tests(stereonav_vision_tests DISCOVERY_MODE PRE_TEST DISCOVERY_TIMEOUT 120)
endif()
if(TARGET stereonav_vision AND CMAKE_SYSTEM_NAME STREQUAL "Linux" AND NOT STEREONAV_SANITIZE)  # it interposes malloc, which ASan owns
  add_executable(stereonav_vision_alloc_count vision/alloc_count_main.cpp)
  target_link_libraries(stereonav_vision_alloc_count PRIVATE stereonav_vision)
  target_include_directories(stereonav_vision_alloc_count PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  add_test(NAME FrontEndAllocations.BoundedPerFrame COMMAND stereonav_vision_alloc_count)
endif()
