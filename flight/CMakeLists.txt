# Flight software. stereonav_core is Eigen-only (portable down to Cortex-M7); stereonav_vision
# adds the OpenCV image front-end for Linux-class payload computers.

set(STEREONAV_CORE_SOURCES
  src/geometry/triangulation.cpp
  src/estimation/motion_estimator.cpp
  src/estimation/motion_estimator_weights.cpp  # compiled without FP contraction, below
  src/estimation/motion_tracker.cpp
  src/platform/cycles.cpp
  # Packet link and the flight pipeline (issue 9): allocation-free, part of the core.
  src/io/crc16.cpp
  src/io/space_packet.cpp
  src/app/pipeline.cpp
  src/app/pipeline_mono.cpp  # issue 9: the MONO_POSE slot
  src/app/pipeline_filter.cpp  # issue 9: the FILTER slot (paper 002)
  src/estimation/mono_pose.cpp
  src/filter/relative_nav_filter.cpp
)

add_library(stereonav_core STATIC ${STEREONAV_CORE_SOURCES})
# The estimator's four-lane float weight pass rounds the same on every target: no a*b+c fused
# into one multiply-add (GCC's default where the target has FMA, aarch64 and Cortex-M7), so that
# the host and the flight build form bit-identical weights (motion_estimator_weights.cpp).
set(STEREONAV_NO_CONTRACT_SOURCES src/estimation/motion_estimator_weights.cpp)
set_source_files_properties(${STEREONAV_NO_CONTRACT_SOURCES} PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
# The estimator's per-row passes are loops of 20-40 iterations over a short body: unrolled, they
# lose most of their loop overhead (x86-64: -3 % of the call's instructions, docs/results.md
# section 4). Their bodies hold more live values than x86-64 has vector registers, so they are also
# scheduled before register allocation with the pressure-aware model (GCC leaves that first pass
# off on x86-64; aarch64 runs it by default): fewer spills, -1.5 % there. Neither flag reorders
# floating-point operations, so the results are bit for bit the same. Not on the bare-metal
# build, which is optimised for size. (The scheduling flags are GCC's; clang, the sanitizer
# build's compiler, has no such pass to enable.)
if(NOT STEREONAV_BARE_METAL)
  set_property(SOURCE src/estimation/motion_estimator.cpp ${STEREONAV_NO_CONTRACT_SOURCES}
               APPEND PROPERTY COMPILE_OPTIONS -funroll-loops)
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
    set_property(SOURCE src/estimation/motion_estimator.cpp ${STEREONAV_NO_CONTRACT_SOURCES}
                 APPEND PROPERTY COMPILE_OPTIONS -fschedule-insns -fsched-pressure)
  endif()
endif()
# Absolute paths, for test builds that recompile the core with other flags (tests/cpp/noalloc).
set(STEREONAV_CORE_SOURCES_ABS "")
foreach(src ${STEREONAV_CORE_SOURCES})
  list(APPEND STEREONAV_CORE_SOURCES_ABS ${CMAKE_CURRENT_SOURCE_DIR}/${src})
endforeach()
set(STEREONAV_CORE_SOURCES_ABS ${STEREONAV_CORE_SOURCES_ABS} PARENT_SCOPE)
set(STEREONAV_NO_CONTRACT_SOURCES_ABS ${CMAKE_CURRENT_SOURCE_DIR}/${STEREONAV_NO_CONTRACT_SOURCES} PARENT_SCOPE)
add_library(stereonav::core ALIAS stereonav_core)
target_include_directories(stereonav_core PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(stereonav_core PUBLIC stereonav_eigen)
target_compile_options(stereonav_core PRIVATE
  -Wall -Wextra -Wshadow -Wconversion -Wno-sign-conversion -Wdouble-promotion -Wno-double-promotion
  $<$<COMPILE_LANGUAGE:CXX>:-fno-exceptions -fno-rtti>
  # GCC 12 reports false array-bounds/stringop warnings inside Eigen's vectorised fixed-size
  # kernels (NEON on aarch64: a 4-lane load of a Vec3<float> that Eigen never dereferences past).
  -Wno-array-bounds $<$<CXX_COMPILER_ID:GNU>:-Wno-stringop-overflow>)
if(STEREONAV_WARNINGS_AS_ERRORS)
  target_compile_options(stereonav_core PRIVATE -Werror)
endif()
# aarch64 cycle counter: PMCCNTR_EL0 instead of CNTVCT_EL0, for targets whose kernel/firmware
# grants EL0 access to the PMU (platform/cycles.hpp); off by default (the read traps otherwise).
option(STEREONAV_AARCH64_PMCCNTR "aarch64: cycles_now() reads PMCCNTR_EL0 (needs PMUSERENR_EL0.EN)" OFF)
if(STEREONAV_AARCH64_PMCCNTR)
  target_compile_definitions(stereonav_core PUBLIC STEREONAV_AARCH64_PMCCNTR)
endif()

if(STEREONAV_BARE_METAL)
  # A link test: the core linked into a bare-metal image with nano/nosys specs, plus the size
  # report (text/data/bss) of the core archive and of the image, printed by the build.
  add_executable(stereonav_m7_link_test app/m7_link_test.cpp)
  target_link_libraries(stereonav_m7_link_test PRIVATE stereonav_core)
  target_compile_options(stereonav_m7_link_test PRIVATE -fno-exceptions -fno-rtti)
  set_target_properties(stereonav_m7_link_test PROPERTIES SUFFIX ".elf")
  find_program(STEREONAV_SIZE NAMES arm-none-eabi-size size REQUIRED)
  add_custom_command(TARGET stereonav_m7_link_test POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E echo "== Cortex-M7 size report: flight core (per object) =="
    COMMAND ${STEREONAV_SIZE} -t $<TARGET_FILE:stereonav_core>
    COMMAND ${CMAKE_COMMAND} -E echo "== Cortex-M7 size report: link-test image =="
    COMMAND ${STEREONAV_SIZE} $<TARGET_FILE:stereonav_m7_link_test>
    VERBATIM)
  # The flight pipeline of stereonav-fsw (issue 9) in its own bare-metal image.
  add_executable(stereonav_m7_pipeline_link_test app/m7_pipeline_link_test.cpp)
  target_link_libraries(stereonav_m7_pipeline_link_test PRIVATE stereonav_core)
  target_compile_options(stereonav_m7_pipeline_link_test PRIVATE -fno-exceptions -fno-rtti)
  set_target_properties(stereonav_m7_pipeline_link_test PROPERTIES SUFFIX ".elf")
  add_custom_command(TARGET stereonav_m7_pipeline_link_test POST_BUILD
    COMMAND ${CMAKE_COMMAND} -E echo "== Cortex-M7 size report: pipeline link-test image =="
    COMMAND ${STEREONAV_SIZE} $<TARGET_FILE:stereonav_m7_pipeline_link_test>
    VERBATIM)
endif()

# stereonav-fsw (issue 9): the flight executable, hosted only (POSIX stdin/stdout or a tty).
# Built at build/<host|aarch64>/flight/stereonav-fsw; the HIL driver finds it there.
if(STEREONAV_BUILD_APP AND NOT STEREONAV_BARE_METAL)
  add_executable(stereonav-fsw app/stereonav_fsw.cpp)
  target_link_libraries(stereonav-fsw PRIVATE stereonav_core)
  target_compile_options(stereonav-fsw PRIVATE -Wall -Wextra -Wshadow -Wconversion -Wno-sign-conversion
                         -fno-exceptions -fno-rtti)
  if(STEREONAV_WARNINGS_AS_ERRORS)
    target_compile_options(stereonav-fsw PRIVATE -Werror)
  endif()
endif()

# --- Image front-end (STEREONAV_BUILD_VISION): Debian's OpenCV, for Linux payload computers ------
if(STEREONAV_BUILD_VISION)
  find_package(OpenCV REQUIRED COMPONENTS core imgproc video)
  add_library(stereonav_vision STATIC src/vision/stereo_match.cpp src/vision/front_end.cpp)
  add_library(stereonav::vision ALIAS stereonav_vision)
  target_include_directories(stereonav_vision PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_include_directories(stereonav_vision SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(stereonav_vision PUBLIC stereonav_core ${OpenCV_LIBS})
  # OpenCV reports errors by exception, so this library keeps exceptions on and catches them at
  # its entry points (front_end.cpp); no RTTI is needed.
  target_compile_options(stereonav_vision PRIVATE -Wall -Wextra -Wshadow -Wconversion -Wno-sign-conversion
                         -Wno-array-bounds -Wno-stringop-overflow)
  if(STEREONAV_WARNINGS_AS_ERRORS)
    target_compile_options(stereonav_vision PRIVATE -Werror)
  endif()
endif()
