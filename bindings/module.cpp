// stereonav.flight: the flight software bound for the Python harness.
#include "common.hpp"

namespace py = pybind11;
using namespace stereonav;

PYBIND11_MODULE(flight, m) {
  m.doc() =
      "stereonav flight software (C++17, static allocation) bound with pybind11.\n"
      "Conventions: DESIGN.md section 3 / docs/conventions.md. numpy in, numpy out, SI units.";
  m.attr("__version__") = STEREONAV_VERSION;

  py::enum_<Status>(m, "Status", "Status code returned by every flight entry point.")
      .value("OK", Status::kOk)
      .value("INVALID_ARGUMENT", Status::kInvalidArgument)
      .value("NON_FINITE", Status::kNonFinite)
      .value("NON_POSITIVE_DISPARITY", Status::kNonPositiveDisparity)
      .value("OUT_OF_RANGE", Status::kOutOfRange)
      .value("TOO_FEW_POINTS", Status::kTooFewPoints)
      .value("DEGENERATE", Status::kDegenerate)
      .value("NOT_CONVERGED", Status::kNotConverged)
      .value("CAPACITY_EXCEEDED", Status::kCapacityExceeded)
      .value("NO_CONSENSUS", Status::kNoConsensus)
      .value("REJECTED", Status::kRejected)
      .value("NOT_INITIALISED", Status::kNotInitialised)
      .value("BAD_TIME", Status::kBadTime)
      .value("NOT_POSITIVE_DEFINITE", Status::kNotPositiveDefinite)
      .value("MALFORMED_PACKET", Status::kMalformedPacket);
  m.def("status_name", [](int code) { return std::string(to_string(static_cast<Status>(code))); },
        py::arg("code"), "Short name of a status code.");

  py_bind::bind_math(m);
  py_bind::bind_geometry(m);
  py_bind::bind_estimation(m);
  py_bind::bind_tracker(m);
  py_bind::bind_app(m);  // issue 9
  py_bind::bind_mono(m);
#ifdef STEREONAV_HAVE_VISION
  py_bind::bind_vision(m);
#endif
  py_bind::bind_filter(m);
}
