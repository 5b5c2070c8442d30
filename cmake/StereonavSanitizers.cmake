# Sanitizer and fuzzing builds (Clang, from Debian's clang and libclang-rt-14-dev).
#   STEREONAV_SANITIZE=ON    every target with AddressSanitizer + UndefinedBehaviorSanitizer; any
#                            report aborts the test (no recovery), so ctest fails on a finding.
#   STEREONAV_BUILD_FUZZ=ON  also the libFuzzer harnesses of tests/fuzz (implies SANITIZE); all
#                            code gets libFuzzer's coverage instrumentation (fuzzer-no-link).
# The no-heap test (tests/cpp/noalloc) interposes malloc itself and is left out of these builds:
# ASan owns malloc there.
option(STEREONAV_SANITIZE "Build with AddressSanitizer + UndefinedBehaviorSanitizer" OFF)
option(STEREONAV_BUILD_FUZZ "libFuzzer harnesses (Clang only; implies STEREONAV_SANITIZE)" OFF)

if(STEREONAV_BUILD_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "STEREONAV_BUILD_FUZZ needs Clang (libFuzzer): configure with "
                        "-DCMAKE_C_COMPILER=clang -DCMAKE_CXX_COMPILER=clang++ (make test-sanitize does)")
  endif()
  set(STEREONAV_SANITIZE ON CACHE BOOL "" FORCE)
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()

if(STEREONAV_SANITIZE)
  if(STEREONAV_BARE_METAL)
    message(FATAL_ERROR "STEREONAV_SANITIZE: not available for the bare-metal build")
  endif()
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
