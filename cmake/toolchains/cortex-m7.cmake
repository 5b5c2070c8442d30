# Bare-metal Cortex-M7 (arm-none-eabi GCC with newlib): the Eigen-only flight core and a link-test
# executable. No exceptions, no RTTI, hard-float FPv5 with 16 double registers.
set(CMAKE_SYSTEM_NAME Generic)
set(CMAKE_SYSTEM_PROCESSOR arm)
set(CMAKE_C_COMPILER arm-none-eabi-gcc)
set(CMAKE_CXX_COMPILER arm-none-eabi-g++)
set(CMAKE_TRY_COMPILE_TARGET_TYPE STATIC_LIBRARY)
set(STEREONAV_BARE_METAL ON CACHE BOOL "" FORCE)

set(_m7 "-mcpu=cortex-m7 -mthumb -mfpu=fpv5-d16 -mfloat-abi=hard")
# -fstack-usage writes each function's frame (.su), -fcallgraph-info=su the call graph with those
# frames (.ci): tools/profile/profile.py sums them along the deepest call path (worst stack depth).
set(_m7_stack "-fstack-usage -fcallgraph-info=su")
set(CMAKE_C_FLAGS_INIT "${_m7} -ffunction-sections -fdata-sections ${_m7_stack}")
set(CMAKE_CXX_FLAGS_INIT
    "${_m7} -ffunction-sections -fdata-sections ${_m7_stack} -fno-exceptions -fno-rtti -fno-threadsafe-statics")
set(CMAKE_EXE_LINKER_FLAGS_INIT "${_m7} --specs=nano.specs --specs=nosys.specs -Wl,--gc-sections")
set(CMAKE_FIND_ROOT_PATH_MODE_PROGRAM NEVER)
set(CMAKE_FIND_ROOT_PATH_MODE_LIBRARY ONLY)
set(CMAKE_FIND_ROOT_PATH_MODE_INCLUDE ONLY)
