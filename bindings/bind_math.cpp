// Bindings of flight/include/stereonav/math: MRP, quaternions, Krylov angles, PRNG.
#include <vector>

#include "common.hpp"
#include "stereonav/math/krylov.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"

namespace stereonav {
namespace py_bind {

namespace {

using V3 = Vec3<double>;
using M3 = Mat3<double>;

/// Apply f: (3,) -> (3,3) over a (3,) or (N,3) input.
template <typename F>
py::array map_vec3_to_mat3(const Arr& a, const char* name, F f) {
  bool batched = false;
  const py::ssize_t n = check_shape(a, name, {3}, &batched);
  std::vector<py::ssize_t> shape = batched ? std::vector<py::ssize_t>{n, 3, 3} : std::vector<py::ssize_t>{3, 3};
  py::array_t<double> out(shape);
  const double* in = a.data();
  double* o = out.mutable_data();
  for (py::ssize_t k = 0; k < n; ++k) {
    const M3 C = f(V3(in[3 * k], in[3 * k + 1], in[3 * k + 2]));
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 3; ++j) o[9 * k + 3 * i + j] = C(i, j);
  }
  return std::move(out);
}

/// Apply f over a (K,) or (N,K) input to a (M,) or (N,M) output.
template <int K, int M, typename F>
py::array map_vec(const Arr& a, const char* name, F f) {
  bool batched = false;
  const py::ssize_t n = check_shape(a, name, {K}, &batched);
  std::vector<py::ssize_t> shape = batched ? std::vector<py::ssize_t>{n, M} : std::vector<py::ssize_t>{M};
  py::array_t<double> out(shape);
  const double* in = a.data();
  double* o = out.mutable_data();
  for (py::ssize_t k = 0; k < n; ++k) {
    Eigen::Matrix<double, K, 1> v;
    for (int i = 0; i < K; ++i) v(i) = in[K * k + i];
    const Eigen::Matrix<double, M, 1> r = f(v);
    for (int i = 0; i < M; ++i) o[M * k + i] = r(i);
  }
  return std::move(out);
}

V3 to_v3(const Arr& a, const char* name) {
  check_shape(a, name, {3}, nullptr, false);
  return V3(a.data()[0], a.data()[1], a.data()[2]);
}

}  // namespace

void bind_math(py::module_& m) {
  m.def("mrp_to_dcm",
        [](const Arr& sigma) {
          return map_vec3_to_mat3(sigma, "sigma", [](const V3& s) {
            M3 C;
            throw_if_failed(mrp_to_dcm(s, C), "mrp_to_dcm");
            return C;
          });
        },
        py::arg("sigma"),
        "Passive DCM A(sigma) of paper 000 eq 12 (Basilisk MRP2C). sigma: (3,) or (N,3).");
  m.def("dcm_to_mrp",
        [](const Arr& C) {
          bool batched = false;
          const py::ssize_t n = check_shape(C, "C", {3, 3}, &batched);
          std::vector<py::ssize_t> shape = batched ? std::vector<py::ssize_t>{n, 3} : std::vector<py::ssize_t>{3};
          py::array_t<double> out(shape);
          for (py::ssize_t k = 0; k < n; ++k) {
            M3 c = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(C.data() + 9 * k);
            V3 s;
            throw_if_failed(dcm_to_mrp(c, s), "dcm_to_mrp (C must be a rotation matrix)");
            for (int i = 0; i < 3; ++i) out.mutable_data()[3 * k + i] = s(i);
          }
          return out;
        },
        py::arg("C"), "Short-set MRP (|sigma| <= 1) of a rotation matrix; C: (3,3) or (N,3,3).");
  m.def("mrp_compose",
        [](const Arr& s1, const Arr& s2) {
          V3 out;
          throw_if_failed(mrp_compose(to_v3(s1, "s1"), to_v3(s2, "s2"), out), "mrp_compose");
          return out;
        },
        py::arg("s1"), py::arg("s2"),
        "MRP of 'first s1, then s2': mrp_to_dcm(result) = mrp_to_dcm(s2) @ mrp_to_dcm(s1).");
  m.def("mrp_shadow",
        [](const Arr& s) {
          V3 out;
          throw_if_failed(mrp_shadow(to_v3(s, "sigma"), out), "mrp_shadow");
          return out;
        },
        py::arg("sigma"), "Shadow set -sigma/|sigma|^2 (same attitude); ValueError at sigma = 0.");
  m.def("mrp_short", [](const Arr& s) { return map_vec<3, 3>(s, "sigma", [](const V3& v) { return mrp_short(v); }); },
        py::arg("sigma"), "The set with |sigma| <= 1 (shadow switch when |sigma| > 1).");
  m.def("mrp_bmat", [](const Arr& s) { return map_vec3_to_mat3(s, "sigma", [](const V3& v) { return mrp_bmat(v); }); },
        py::arg("sigma"), "B(sigma) of d(sigma)/dt = 1/4 B(sigma) omega.");
  m.def("mrp_rate",
        [](const Arr& s, const Arr& w) { return V3(mrp_rate(to_v3(s, "sigma"), to_v3(w, "omega"))); },
        py::arg("sigma"), py::arg("omega"), "MRP kinematics d(sigma)/dt = 1/4 B(sigma) omega [1/s].");
  m.def("mrp_principal_angle", [](const Arr& s) { return mrp_principal_angle(to_v3(s, "sigma")); },
        py::arg("sigma"), "Principal rotation angle 4 atan|sigma| [rad] of the short set.");
  m.def("mrp_to_quat",
        [](const Arr& s) { return map_vec<3, 4>(s, "sigma", [](const V3& v) { return quat_from_mrp(v); }); },
        py::arg("sigma"), "Unit quaternion (scalar first) of an MRP.");
  m.def("quat_to_mrp",
        [](const Arr& q) {
          return map_vec<4, 3>(q, "q", [](const Vec4<double>& v) {
            if (!all_finite(v) || !(v.norm() > 0)) throw py::value_error("quat_to_mrp: q must be finite and non-zero");
            return mrp_from_quat(Vec4<double>(v.normalized()));
          });
        },
        py::arg("q"), "Short-set MRP of a quaternion (scalar first; normalised first).");
  m.def("quat_to_dcm",
        [](const Arr& q) {
          check_shape(q, "q", {4}, nullptr, false);
          Vec4<double> v(q.data()[0], q.data()[1], q.data()[2], q.data()[3]);
          if (!all_finite(v) || !(v.norm() > 0)) throw py::value_error("quat_to_dcm: q must be finite and non-zero");
          return M3(dcm_from_quat(Vec4<double>(v.normalized())));
        },
        py::arg("q"), "Passive DCM of a quaternion (scalar first).");
  m.def("dcm_to_quat",
        [](const Arr& C) {
          check_shape(C, "C", {3, 3}, nullptr, false);
          M3 c = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(C.data());
          V3 s;
          throw_if_failed(dcm_to_mrp(c, s), "dcm_to_quat (C must be a rotation matrix)");
          return Vec4<double>(quat_from_dcm(c));
        },
        py::arg("C"), "Quaternion (scalar first, beta0 >= 0) of a rotation matrix (Sheppard).");
  m.def("krylov_to_dcm", [](double theta, double psi, double phi) { return M3(dcm_from_krylov(theta, psi, phi)); },
        py::arg("theta"), py::arg("psi"), py::arg("phi"),
        "Paper 001 transition matrix from Krylov angles pitch theta, yaw psi, roll phi [rad].");
  m.def("dcm_to_krylov",
        [](const Arr& C) {
          check_shape(C, "C", {3, 3}, nullptr, false);
          M3 c = Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>>(C.data());
          return V3(krylov_from_dcm(c));
        },
        py::arg("C"), "Krylov angles (theta, psi, phi) [rad] of a transition matrix.");

  py::class_<Prng>(m, "Prng", "Deterministic xoshiro256** generator seeded by SplitMix64 (no global state).")
      .def(py::init<std::uint64_t>(), py::arg("seed") = 0)
      .def("next", &Prng::next, "Next 64 random bits.")
      .def("uniform", [](Prng& r) { return r.uniform<double>(); }, "Uniform in [0, 1).")
      .def("normal", [](Prng& r) { return r.normal<double>(); }, "Standard normal (Box-Muller).");
}

}  // namespace py_bind
}  // namespace stereonav
