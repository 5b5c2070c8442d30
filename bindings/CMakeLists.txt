# pybind11 module stereonav.flight: the flight library, double precision, numpy in / numpy out.
find_package(Python COMPONENTS Interpreter Development.Module REQUIRED)
find_package(pybind11 CONFIG REQUIRED)

pybind11_add_module(flight MODULE
  module.cpp
  bind_math.cpp
  bind_geometry.cpp
  bind_estimation.cpp
  bind_tracker.cpp
  bind_app.cpp  # the flight pipeline of stereonav-fsw (issue 9)
  bind_mono.cpp
  bind_filter.cpp
)
target_link_libraries(flight PRIVATE stereonav_core)
target_compile_definitions(flight PRIVATE STEREONAV_VERSION="${PROJECT_VERSION}")
install(TARGETS flight LIBRARY DESTINATION stereonav)

# The image front-end (FrontEnd, FrontEndConfig) when the OpenCV library is built.
if(TARGET stereonav_vision)
  target_sources(flight PRIVATE bind_vision.cpp)
  target_link_libraries(flight PRIVATE stereonav_vision)
  target_compile_definitions(flight PRIVATE STEREONAV_HAVE_VISION=1)
endif()
