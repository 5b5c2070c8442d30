# Instruction-count benchmark drivers (run under callgrind by tools/bench/*.py).
add_executable(stereonav_bench_estimator estimator_instructions.cpp)
target_include_directories(stereonav_bench_estimator PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_bench_estimator PRIVATE stereonav_core)

# Stage driver of the profile tool (tools/profile/profile.py: callgrind on the host, the qemu
# instruction-count plugin on aarch64).
add_executable(stereonav_profile_stages ${PROJECT_SOURCE_DIR}/tools/profile/stage_instructions.cpp)
target_include_directories(stereonav_profile_stages PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_profile_stages PRIVATE stereonav_core)
# valgrind's client-request headers are architecture-independent (valgrind.h carries the request
# sequence of each platform, aarch64's included) but live outside the cross sysroot: the aarch64
# driver gets a copy of the two it uses, so callgrind for arm64 toggles on the same markers as the
# host's (profile.py, "callgrind on both instruction sets"). Only this driver sees them.
if(CMAKE_CROSSCOMPILING AND CMAKE_SYSTEM_PROCESSOR MATCHES "^(aarch64|arm64)$")
  find_path(STEREONAV_VALGRIND_INCLUDE valgrind/callgrind.h NO_CMAKE_FIND_ROOT_PATH)
  if(STEREONAV_VALGRIND_INCLUDE)
    file(COPY ${STEREONAV_VALGRIND_INCLUDE}/valgrind/valgrind.h ${STEREONAV_VALGRIND_INCLUDE}/valgrind/callgrind.h
         DESTINATION ${CMAKE_CURRENT_BINARY_DIR}/valgrind-include/valgrind)
    target_include_directories(stereonav_profile_stages SYSTEM PRIVATE ${CMAKE_CURRENT_BINARY_DIR}/valgrind-include)
  endif()
endif()

# Adversarial driver of the worst-case cost check (tools/profile/worst_case.py, issue 10 item 4).
add_executable(stereonav_worst_case ${PROJECT_SOURCE_DIR}/tools/profile/worst_case.cpp)
target_include_directories(stereonav_worst_case PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_worst_case PRIVATE stereonav_core)
