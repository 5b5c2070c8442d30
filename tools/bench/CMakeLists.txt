# Instruction-count benchmark drivers (run under callgrind by tools/bench/*.py).
add_executable(stereonav_bench_estimator estimator_instructions.cpp)
target_include_directories(stereonav_bench_estimator PRIVATE ${PROJECT_SOURCE_DIR}/tests/cpp)
target_link_libraries(stereonav_bench_estimator PRIVATE stereonav_core)
