# Instruction-count benchmark drivers (run under callgrind by tools/bench/*.py).
add_executable(stereonav_bench_estimator estimator_instructions.cpp)
target_include_directories(stereonav_bench_estimator PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_bench_estimator PRIVATE stereonav_core)

# Stage driver of the profile tool (tools/profile/profile.py: callgrind on the host, the qemu
# instruction-count plugin on aarch64).
add_executable(stereonav_profile_stages ${PROJECT_SOURCE_DIR}/tools/profile/stage_instructions.cpp)
target_include_directories(stereonav_profile_stages PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_profile_stages PRIVATE stereonav_core)

# Adversarial driver of the worst-case cost check (tools/profile/worst_case.py, issue 10 item 4).
add_executable(stereonav_worst_case ${PROJECT_SOURCE_DIR}/tools/profile/worst_case.cpp)
target_include_directories(stereonav_worst_case PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_worst_case PRIVATE stereonav_core)
