// Bindings of flight/include/stereonav/geometry: cameras, triangulation, the measurement model.
#include <cmath>
#include <string>
#include <vector>

#include "common.hpp"
#include "stereonav/geometry/measurement_model.hpp"
#include "stereonav/geometry/triangulation.hpp"

namespace stereonav {
namespace py_bind {

namespace {

using V2 = Vec2<double>;
using V3 = Vec3<double>;

struct PointsAndStatus {
  py::array_t<double> points;
  py::array_t<std::uint8_t> status;
};

/// Check a pair of (N,2) pixel arrays of equal N.
py::ssize_t check_pixel_pair(const Arr& l, const Arr& r) {
  check_shape(l, "uv_left", {2}, nullptr, true);
  check_shape(r, "uv_right", {2}, nullptr, true);
  if (l.ndim() != 2 || r.ndim() != 2) throw py::value_error("uv_left and uv_right must be (N, 2) arrays");
  if (l.shape(0) != r.shape(0))
    throw py::value_error("uv_left and uv_right must have the same number of rows, got " +
                          std::to_string(l.shape(0)) + " and " + std::to_string(r.shape(0)));
  return l.shape(0);
}

/// Run a per-point triangulation f(i, point&) -> Status over n rows into (points, status) arrays;
/// failed rows get NaN points (the status says why), so Python never sees a silent NaN.
template <typename F>
py::tuple run_points(py::ssize_t n, F f) {
  py::array_t<double> pts({n, py::ssize_t(3)});
  py::array_t<std::uint8_t> st({n});
  auto P = pts.mutable_unchecked<2>();
  auto S = st.mutable_unchecked<1>();
  for (py::ssize_t i = 0; i < n; ++i) {
    V3 p;
    const Status s = f(i, p);
    S(i) = static_cast<std::uint8_t>(s);
    for (int k = 0; k < 3; ++k) P(i, k) = ok(s) ? p(k) : std::nan("");
  }
  return py::make_tuple(pts, st);
}

/// Round a pixel coordinate to Q.8, or report why it cannot be represented.
Status to_q8(double x, std::int32_t& q) {
  if (!std::isfinite(x)) return Status::kNonFinite;
  const double v = std::round(x * 256.0);
  if (std::abs(v) > 2147483647.0) return Status::kOutOfRange;
  q = static_cast<std::int32_t>(v);
  return Status::kOk;
}

}  // namespace

void bind_geometry(py::module_& m) {
  py::class_<StereoCamera<double>>(m, "StereoCamera",
                                   "Rectified parallel stereo pair (DESIGN.md section 3): left camera at the "
                                   "origin, right camera at (0, B, 0); x boresight, y = image u, z = image v.")
      .def(py::init([](double f, double cx, double cy, double b) {
             StereoCamera<double> c;
             c.focal_px = f;
             c.cx_px = cx;
             c.cy_px = cy;
             c.baseline_m = b;
             const Status s = c.validate();
             if (!ok(s))
               throw py::value_error(std::string("StereoCamera: ") + to_string(s) +
                                     " (need finite f > 0, 0 < baseline_m <= 8, f*B <= 32768 px m)");
             return c;
           }),
           py::arg("focal_px"), py::arg("cx"), py::arg("cy"), py::arg("baseline_m"))
      .def_readonly("focal_px", &StereoCamera<double>::focal_px, "[px]")
      .def_readonly("cx", &StereoCamera<double>::cx_px, "[px]")
      .def_readonly("cy", &StereoCamera<double>::cy_px, "[px]")
      .def_readonly("baseline_m", &StereoCamera<double>::baseline_m, "[m]")
      .def("__repr__", [](const StereoCamera<double>& c) {
        return "StereoCamera(focal_px=" + std::to_string(c.focal_px) + ", cx=" + std::to_string(c.cx_px) +
               ", cy=" + std::to_string(c.cy_px) + ", baseline_m=" + std::to_string(c.baseline_m) + ")";
      });

  py::class_<PhotoCamera<double>>(m, "PhotoCamera",
                                  "One camera of a general rig (paper 000 eqs 2-3): image orientation matrix C, "
                                  "focal length, principal point and projection centre in the left camera's ICS.")
      .def(py::init([](const Arr& C, double f, double cx, double cy, const Arr& centre) {
             check_shape(C, "C", {3, 3}, nullptr, false);
             check_shape(centre, "centre_m", {3}, nullptr, false);
             PhotoCamera<double> c;
             c.C = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(C.data());
             c.focal_px = f;
             c.cx_px = cx;
             c.cy_px = cy;
             c.centre_m = V3(centre.data()[0], centre.data()[1], centre.data()[2]);
             if (!(f > 0)) throw py::value_error("PhotoCamera: focal_px must be > 0");
             return c;
           }),
           py::arg("C"), py::arg("focal_px"), py::arg("cx"), py::arg("cy"), py::arg("centre_m"));

  m.def("image_orientation_matrix", [](double a, double w, double x) { return Mat3<double>(image_orientation_matrix(a, w, x)); },
        py::arg("alpha"), py::arg("omega"), py::arg("chi"),
        "Paper 000's image orientation matrix C from the exterior angles [rad] (printed c21, c22 corrected).");

  m.def("triangulate",
        [](const StereoCamera<double>& cam, const Arr& l, const Arr& r) {
          const py::ssize_t n = check_pixel_pair(l, r);
          auto L = l.unchecked<2>();
          auto R = r.unchecked<2>();
          return run_points(n, [&](py::ssize_t i, V3& p) {
            return triangulate_parallel(cam, V2(L(i, 0), L(i, 1)), V2(R(i, 0), R(i, 1)), p);
          });
        },
        py::arg("camera"), py::arg("uv_left"), py::arg("uv_right"),
        "Parallel-stereo triangulation (paper 000 eq 9). uv_left, uv_right: (N,2) pixels (v_R unused).\n"
        "Returns (points (N,3) [m], status (N,) uint8); failed rows are NaN and say why in status.");

  m.def("triangulate_fixed",
        [](const StereoCamera<double>& cam, const Arr& l, const Arr& r) {
          const py::ssize_t n = check_pixel_pair(l, r);
          StereoCameraQ q;
          throw_if_failed(quantise_camera(cam, q), "triangulate_fixed: camera");
          auto L = l.unchecked<2>();
          auto R = r.unchecked<2>();
          return run_points(n, [&](py::ssize_t i, V3& p) {
            PixelQ8 lq;
            std::int32_t ur = 0;
            Status s = to_q8(L(i, 0), lq.u);
            if (ok(s)) s = to_q8(L(i, 1), lq.v);
            if (ok(s)) s = to_q8(R(i, 0), ur);
            if (!ok(s)) return s;
            PointQ16 out;
            s = triangulate_parallel_fixed(q, lq, ur, out);
            if (ok(s)) p = V3(out.x, out.y, out.z) / 65536.0;
            return s;
          });
        },
        py::arg("camera"), py::arg("uv_left"), py::arg("uv_right"),
        "Fixed-point eq 9: inputs rounded to Q23.8 pixels, integer-only arithmetic, Q15.16 metres out.\n"
        "Returns (points (N,3) [m], status (N,) uint8) like triangulate().");

  m.def("fixed_error_bound_m", &fixed_error_bound_m, py::arg("c_px"), py::arg("baseline_q16"),
        "Documented worst-case error [m] of one fixed-point coordinate against double on the same quantised "
        "inputs; c_px is f, u - cx or v - cy.");

  m.def("triangulate_general",
        [](const PhotoCamera<double>& c1, const PhotoCamera<double>& c2, const Arr& l, const Arr& r) {
          const py::ssize_t n = check_pixel_pair(l, r);
          auto L = l.unchecked<2>();
          auto R = r.unchecked<2>();
          return run_points(n, [&](py::ssize_t i, V3& p) {
            return triangulate_general(c1, c2, V2(L(i, 0), L(i, 1)), V2(R(i, 0), R(i, 1)), p);
          });
        },
        py::arg("cam1"), py::arg("cam2"), py::arg("uv1"), py::arg("uv2"),
        "General direct photogrammetric intersection (paper 000 eqs 2-7). Returns (points (N,3), status (N,)).");

  m.def("unit_vector_cost",
        [](const Arr& sigma, const Arr& r_c, const Arr& p_t, const Arr& p_t1) {
          check_shape(sigma, "sigma", {3}, nullptr, false);
          check_shape(r_c, "r_c", {3}, nullptr, false);
          check_shape(p_t, "p_t", {3}, nullptr, true);
          check_shape(p_t1, "p_t1", {3}, nullptr, true);
          if (p_t.ndim() != 2 || p_t1.ndim() != 2 || p_t.shape(0) != p_t1.shape(0))
            throw py::value_error("p_t and p_t1 must be (N,3) arrays with the same N");
          const py::ssize_t n = p_t.shape(0);
          if (n > static_cast<py::ssize_t>(cap::kMaxLandmarks))
            throw py::value_error("unit_vector_cost: at most " + std::to_string(cap::kMaxLandmarks) + " points");
          std::vector<V3> a(static_cast<std::size_t>(n)), b(static_cast<std::size_t>(n));
          for (py::ssize_t i = 0; i < n; ++i) {
            a[i] = V3(p_t.data()[3 * i], p_t.data()[3 * i + 1], p_t.data()[3 * i + 2]);
            b[i] = V3(p_t1.data()[3 * i], p_t1.data()[3 * i + 1], p_t1.data()[3 * i + 2]);
          }
          double L = 0;
          throw_if_failed(unit_vector_cost(V3(sigma.data()[0], sigma.data()[1], sigma.data()[2]),
                                           V3(r_c.data()[0], r_c.data()[1], r_c.data()[2]), a.data(), b.data(),
                                           static_cast<std::size_t>(n), L),
                          "unit_vector_cost");
          return L;
        },
        py::arg("sigma"), py::arg("r_c"), py::arg("p_t"), py::arg("p_t1"),
        "Paper 000 eq 13: L = 1/n sum |m_i(t+1) - A(sigma)(p_t - r_c)/|p_t - r_c||^2 over (N,3) points [m].");

  m.attr("MAX_LANDMARKS") = cap::kMaxLandmarks;
}

}  // namespace py_bind
}  // namespace stereonav
