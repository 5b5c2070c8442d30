// Shared helpers of the pybind11 module: numpy shape checks with clear errors, status mapping.
#pragma once

#include <pybind11/eigen.h>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include <string>
#include <utility>

#include "stereonav/config/capacities.hpp"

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

/// The four (N,2) pixel arrays of one frame pair in fixed-capacity buffers (row i = one landmark).
struct PairRows {
  Vec2<double> l0[cap::kMaxLandmarks], r0[cap::kMaxLandmarks], l1[cap::kMaxLandmarks], r1[cap::kMaxLandmarks];
  /// Copy n rows starting at element offset `off` (in doubles) of each array.
  void load(const Arr& a, const Arr& b, const Arr& c, const Arr& d, std::size_t off, std::size_t n) {
    const Arr* src[4] = {&a, &b, &c, &d};
    Vec2<double>* dst[4] = {l0, r0, l1, r1};
    for (int k = 0; k < 4; ++k)
      for (std::size_t i = 0; i < n; ++i)
        dst[k][i] = Vec2<double>(src[k]->data()[off + 2 * i], src[k]->data()[off + 2 * i + 1]);
  }
};

using Counts = py::array_t<long long, py::array::c_style | py::array::forcecast>;
using Mask = py::array_t<bool, py::array::c_style | py::array::forcecast>;

/// Check the padded (P, Nmax, 2) arrays of a sequence and its (P,) counts; returns (P, Nmax).
inline std::pair<py::ssize_t, py::ssize_t> check_sequence(const Arr& a, const Arr& b, const Arr& c, const Arr& d,
                                                          const Counts& count) {
  const Arr* arrs[4] = {&a, &b, &c, &d};
  for (const Arr* x : arrs)
    if (x->ndim() != 3 || x->shape(2) != 2 || x->shape(0) != a.shape(0) || x->shape(1) != a.shape(1))
      throw py::value_error("uvL_t, uvR_t, uvL_t1, uvR_t1 must all be (P, Nmax, 2) arrays");
  const py::ssize_t P = a.shape(0), nmax = a.shape(1);
  if (count.ndim() != 1 || count.shape(0) != P) throw py::value_error("count must be (P,)");
  for (py::ssize_t k = 0; k < P; ++k)
    if (count.data()[k] < 0 || count.data()[k] > nmax || count.data()[k] > static_cast<long long>(cap::kMaxLandmarks))
      throw py::value_error("count[" + std::to_string(k) + "] outside [0, min(Nmax, " +
                            std::to_string(cap::kMaxLandmarks) + ")]");
  return {P, nmax};
}

/// The optional (P, Nmax) truth-inlier mask of a sequence (analysis only); empty when None.
inline Mask optional_mask(const py::object& m, py::ssize_t P, py::ssize_t nmax) {
  if (m.is_none()) return Mask();
  Mask t = m.cast<Mask>();
  if (t.ndim() != 2 || t.shape(0) != P || t.shape(1) != nmax) throw py::value_error("truth_inliers must be (P, Nmax) bool");
  return t;
}

void bind_math(py::module_& m);
void bind_geometry(py::module_& m);
void bind_estimation(py::module_& m);
void bind_tracker(py::module_& m);
void bind_app(py::module_& m);  // issue 9: Pipeline, crc16_ccitt, packet_constants
void bind_mono(py::module_& m);
#ifdef STEREONAV_HAVE_VISION
void bind_vision(py::module_& m);  // the OpenCV front-end (STEREONAV_BUILD_VISION)
#endif
void bind_filter(py::module_& m);

}  // namespace py_bind
}  // namespace stereonav
