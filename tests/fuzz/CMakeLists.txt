# libFuzzer harnesses (Clang, ASan + UBSan; see cmake/StereonavSanitizers.cmake). For each
# harness, two ctest entries:
#   Fuzz.<name>.Corpus  replays the committed corpus (tests/fuzz/corpus/<name>): every input that
#                       ever found a defect is kept there as a regression test;
#   Fuzz.<name>.Run     a short seeded fuzzing run (STEREONAV_FUZZ_SECONDS in total, split evenly),
#                       starting from the corpus, writing what it finds under the build tree.
# Longer runs: tools/fuzz.sh (docs/robustness.md).
set(STEREONAV_FUZZ_HARNESSES triangulation estimator tracker packets pipeline filter)
set(STEREONAV_FUZZ_SECONDS 60 CACHE STRING "Total seconds of the ctest fuzzing runs, over all harnesses")
list(LENGTH STEREONAV_FUZZ_HARNESSES n_harnesses)
math(EXPR per_harness "${STEREONAV_FUZZ_SECONDS} / ${n_harnesses}")

foreach(h ${STEREONAV_FUZZ_HARNESSES})
  add_executable(stereonav_fuzz_${h} fuzz_${h}.cpp)
  target_include_directories(stereonav_fuzz_${h} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests/cpp)
  target_link_libraries(stereonav_fuzz_${h} PRIVATE stereonav_core)
  target_link_options(stereonav_fuzz_${h} PRIVATE -fsanitize=fuzzer)
  set(corpus ${CMAKE_CURRENT_SOURCE_DIR}/corpus/${h})
  set(work ${CMAKE_CURRENT_BINARY_DIR}/runs/${h})
  file(MAKE_DIRECTORY ${work} ${CMAKE_CURRENT_BINARY_DIR}/artifacts)
  add_test(NAME Fuzz.${h}.Corpus COMMAND stereonav_fuzz_${h} -runs=0 ${corpus})
  add_test(NAME Fuzz.${h}.Run
           COMMAND stereonav_fuzz_${h} -seed=1 -max_total_time=${per_harness} -timeout=10 -rss_limit_mb=2048
                   -print_final_stats=1 -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/artifacts/${h}- ${work} ${corpus})
  set_tests_properties(Fuzz.${h}.Corpus Fuzz.${h}.Run PROPERTIES
                       ENVIRONMENT "UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1;ASAN_OPTIONS=detect_leaks=1")
endforeach()
