// Shared helpers of the pybind11 module: numpy shape checks with clear errors, status mapping.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>

#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"

namespace stereonav {
namespace py_bind {

namespace py = pybind11;
using Arr = py::array_t<double, py::array::c_style | py::array::forcecast>;

/// Raise ValueError unless `a` has exactly the given trailing shape; returns the leading count
/// (1 when `a` is exactly `trailing`, with *batched = false).
inline py::ssize_t check_shape(const Arr& a, const char* name, std::initializer_list<py::ssize_t> trailing,
                               bool* batched = nullptr, bool allow_batch = true) {
  const py::ssize_t nt = static_cast<py::ssize_t>(trailing.size());
  auto tuple_str = [](const std::string& body, std::size_t n) { return "(" + body + (n == 1 ? ",)" : ")"); };
  std::string want;
  for (auto t : trailing) want += (want.empty() ? "" : ", ") + std::to_string(t);
  std::string got;
  for (py::ssize_t i = 0; i < a.ndim(); ++i) got += (i ? ", " : "") + std::to_string(a.shape(i));
  const std::string msg = std::string(name) + " must have shape " + tuple_str(want, trailing.size()) +
                          (allow_batch ? " or (N, " + want + ")" : "") + ", got " +
                          tuple_str(got, static_cast<std::size_t>(a.ndim()));
  const bool plain = a.ndim() == nt;
  const bool batch = allow_batch && a.ndim() == nt + 1;
  if (!plain && !batch) throw py::value_error(msg);
  py::ssize_t k = 0;
  for (auto t : trailing) {
    if (a.shape(a.ndim() - nt + k) != t) throw py::value_error(msg);
    ++k;
  }
  if (batched) *batched = batch;
  return batch ? a.shape(0) : 1;
}

/// Raise ValueError with the status name when a call failed.
inline void throw_if_failed(Status s, const char* what) {
  if (!ok(s)) throw py::value_error(std::string(what) + ": " + to_string(s));
}

void bind_math(py::module_& m);
void bind_geometry(py::module_& m);
void bind_estimation(py::module_& m);
void bind_tracker(py::module_& m);

}  // namespace py_bind
}  // namespace stereonav
