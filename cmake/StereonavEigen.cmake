# Eigen as one interface target with the alignment macros pinned, so that the flight library, the
# tests and the Python module agree on the layout of every fixed-size Eigen type (ABI safety: a
# Vector4d passed from the module to the library must have the same alignment on both sides).
if(DEFINED STEREONAV_EIGEN_INCLUDE_DIR)
  set(_eigen_inc ${STEREONAV_EIGEN_INCLUDE_DIR})
elseif(CMAKE_CROSSCOMPILING)
  # The target sysroots do not carry Eigen (header-only): use the host's headers explicitly,
  # because a find mode of ONLY for the sysroot would hide them.
  find_path(_eigen_inc NAMES Eigen/Core PATHS /usr/include/eigen3 /usr/local/include/eigen3
            NO_CMAKE_FIND_ROOT_PATH REQUIRED)
else()
  find_package(Eigen3 3.3 REQUIRED NO_MODULE)
  get_target_property(_eigen_inc Eigen3::Eigen INTERFACE_INCLUDE_DIRECTORIES)
endif()

add_library(stereonav_eigen INTERFACE)
target_include_directories(stereonav_eigen SYSTEM INTERFACE ${_eigen_inc})
target_compile_definitions(stereonav_eigen INTERFACE
  EIGEN_MAX_ALIGN_BYTES=16
  EIGEN_MAX_STATIC_ALIGN_BYTES=16
  EIGEN_MPL2_ONLY)
if(STEREONAV_BARE_METAL)
  # No heap on the microcontroller: any Eigen path that would allocate asserts (debug builds).
  target_compile_definitions(stereonav_eigen INTERFACE EIGEN_NO_MALLOC EIGEN_NO_IO)
endif()
