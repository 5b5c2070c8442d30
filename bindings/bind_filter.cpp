// Bindings of the relative-navigation filter of paper 002 (flight/include/stereonav/filter/).
#include <memory>
#include <string>

#include "common.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"

namespace stereonav {
namespace py_bind {

namespace {
using FCfg = RelativeNavConfig<double>;
using Flt = RelativeNavFilter<double>;
using V2 = Vec2<double>;
using V3 = Vec3<double>;
using V6 = Vec6<double>;
using M3 = Mat3<double>;
using M6 = Mat6<double>;

StereoModel parse_model(const std::string& s) {
  if (s == "decorrelated") return StereoModel::kDecorrelated;
  if (s == "independent") return StereoModel::kIndependent;
  if (s == "disparity") return StereoModel::kDisparity;
  throw py::value_error("stereo_model must be 'decorrelated', 'independent' or 'disparity', got '" + s + "'");
}

const char* model_name(StereoModel m) {
  if (m == StereoModel::kIndependent) return "independent";
  if (m == StereoModel::kDisparity) return "disparity";
  return "decorrelated";
}

RelativeDynamics parse_dynamics(const std::string& s) {
  if (s == "eq4") return RelativeDynamics::kLinearEq4;
  if (s == "two_body") return RelativeDynamics::kTwoBody;
  if (s == "two_body_j2") return RelativeDynamics::kTwoBodyJ2;
  throw py::value_error("dynamics must be 'eq4', 'two_body' or 'two_body_j2', got '" + s + "'");
}

const char* dynamics_name(RelativeDynamics d) {
  if (d == RelativeDynamics::kTwoBody) return "two_body";
  if (d == RelativeDynamics::kTwoBodyJ2) return "two_body_j2";
  return "eq4";
}

V2 pixel(const Arr& a, const char* name) {
  check_shape(a, name, {2}, nullptr, false);
  return V2(a.data()[0], a.data()[1]);
}
}  // namespace

void bind_filter(py::module_& m) {
  py::class_<FCfg>(m, "RelativeNavFilterConfig",
                   "Configuration of RelativeNavFilter (paper 002's two-step filter, slips corrected; docs/filter.md).")
      .def(py::init([](const StereoCamera<double>& camera, double pixel_sigma_px, double match_sigma_px,
                       double accel_psd, double mu, double max_substep_s, double gate_bearing_chi2,
                       double gate_depth_chi2, double gate_stereo_chi2, const std::string& stereo_model,
                       const V3& r_camera_C, std::uint32_t bearing_iterations, double max_depth_rel_sigma,
                       const std::string& dynamics, double j2, double r_earth_m, std::uint32_t gate_release_after) {
             FCfg c;
             c.camera = camera;
             c.pixel_sigma_px = pixel_sigma_px;
             c.match_sigma_px = match_sigma_px;
             c.accel_psd = accel_psd;
             c.mu = mu;
             c.max_substep_s = max_substep_s;
             c.gate_bearing_chi2 = gate_bearing_chi2;
             c.gate_depth_chi2 = gate_depth_chi2;
             c.gate_stereo_chi2 = gate_stereo_chi2;
             c.stereo_model = parse_model(stereo_model);
             c.r_camera_C = r_camera_C;
             c.bearing_iterations = bearing_iterations;
             c.max_depth_rel_sigma = max_depth_rel_sigma;
             c.dynamics = parse_dynamics(dynamics);
             c.j2 = j2;
             c.r_earth_m = r_earth_m;
             c.gate_release_after = gate_release_after;
             const Status s = c.validate();
             if (!ok(s))
               throw py::value_error(std::string("RelativeNavFilterConfig: ") + to_string(s) +
                                     " (valid camera; sigmas, mu, max_substep_s and gates > 0; accel_psd >= 0; bearing_iterations 1.." +
                                     std::to_string(cap::kMaxFilterIterations) + ")");
             return c;
           }),
           py::arg("camera"), py::kw_only(), py::arg("pixel_sigma_px") = 0.5, py::arg("match_sigma_px") = 0.5,
           py::arg("accel_psd") = 1e-10, py::arg("mu") = 3.986004418e14, py::arg("max_substep_s") = 10.0,
           py::arg("gate_bearing_chi2") = 13.82, py::arg("gate_depth_chi2") = 10.83,
           py::arg("gate_stereo_chi2") = 16.27, py::arg("stereo_model") = "decorrelated",
           py::arg("r_camera_C") = V3(V3::Zero()), py::arg("bearing_iterations") = 5,
           py::arg("max_depth_rel_sigma") = 0.1, py::arg("dynamics") = "eq4", py::arg("j2") = 1.08262668e-3,
           py::arg("r_earth_m") = 6378137.0, py::arg("gate_release_after") = 3,
           "camera: StereoCamera; sigmas [px] of u_L, v_L and of u_R; accel_psd [m^2/s^3] white-acceleration PSD; "
           "gates: chi-square thresholds (2, 1 and 3 dof); stereo_model: 'decorrelated' (default) or "
           "'independent' (the paper's model) or 'disparity' (step 2 on the pixels: the disparity decorrelated from the bearing); r_camera_C [m]: left camera relative to the chief's reference point; bearing_iterations: "
           "Gauss-Newton iterations of step 1 (iterated EKF, 1..10; 1 = plain EKF); max_depth_rel_sigma: step 2 is "
           "refused (OUT_OF_RANGE) when one frame's depth sigma (eq 3) exceeds this fraction of the estimated depth "
           "(not with 'disparity'); dynamics: the mean's model, 'eq4' (default, the paper's), 'two_body' or "
           "'two_body_j2' (the nonlinear relative motion, EKF); j2 [-], r_earth_m [m]: the J2 term of 'two_body_j2'; "
           "gate_release_after: after this many consecutive rejected measurements of a step, its next one is applied "
           "without the gate (0 = never; a prediction in the gate's tail is not locked out).")
      .def_readonly("camera", &FCfg::camera)
      .def_readonly("pixel_sigma_px", &FCfg::pixel_sigma_px)
      .def_readonly("match_sigma_px", &FCfg::match_sigma_px)
      .def_readonly("accel_psd", &FCfg::accel_psd)
      .def_property_readonly("stereo_model", [](const FCfg& c) { return std::string(model_name(c.stereo_model)); })
      .def_property_readonly("dynamics", [](const FCfg& c) { return std::string(dynamics_name(c.dynamics)); })
      .def_readonly("gate_release_after", &FCfg::gate_release_after);

  py::class_<Flt, std::unique_ptr<Flt>>(
      m, "RelativeNavFilter",
      "Relative position and velocity of a target spacecraft (paper 002): state x = [rho_N, rho_dot_N] [m, m/s] "
      "in ECI, eq 4 dynamics, step 1 line of sight, step 2 stereo with R from the estimated range.")
      .def(py::init([](const FCfg& c) {
             auto f = std::make_unique<Flt>();
             throw_if_failed(f->configure(c), "RelativeNavFilter");
             return f;
           }),
           py::arg("config"))
      .def("initialise",
           [](Flt& f, const V6& x0, const M6& P0, const V3& r_chief_N, const V3& v_chief_N, const M3& dcm_CN) {
             return f.initialise(x0, P0, r_chief_N, v_chief_N, dcm_CN);
           },
           py::arg("x0"), py::arg("P0"), py::arg("r_chief_N"), py::arg("v_chief_N"), py::arg("dcm_CN"),
           "Start from x0 (6,) and P0 (6,6) with the chief's ECI state and the camera attitude; returns a Status.")
      .def("set_chief", [](Flt& f, const V3& r, const V3& v) { return f.set_chief(r, v); }, py::arg("r_chief_N"),
           py::arg("v_chief_N"), "Replace the chief's ECI state (a GNSS fix); returns a Status.")
      .def("set_attitude", [](Flt& f, const M3& d) { return f.set_attitude(d); }, py::arg("dcm_CN"))
      .def("predict", &Flt::predict, py::arg("dt"), "Time update over dt [s] (eq 4); returns a Status.")
      .def("update_bearing", [](Flt& f, const Arr& uv) { return f.update_bearing(pixel(uv, "uv_left")); },
           py::arg("uv_left"), "Step 1: line of sight of the left-image pixel (u_L, v_L) [px]; returns a Status.")
      .def("update_stereo",
           [](Flt& f, const Arr& l, const Arr& r) { return f.update_stereo(pixel(l, "uv_left"), pixel(r, "uv_right")); },
           py::arg("uv_left"), py::arg("uv_right"),
           "Step 2: stereo pixels (u_L, v_L), (u_R, v_R) [px]; returns a Status.")
      .def_property_readonly("x", [](const Flt& f) { return V6(f.x()); }, "state [rho_N (m), rho_dot_N (m/s)] (6,)")
      .def_property_readonly("P", [](const Flt& f) { return M6(f.P()); }, "covariance (6,6)")
      .def_property_readonly("r_chief_N", [](const Flt& f) { return V3(f.r_chief_N()); })
      .def_property_readonly("v_chief_N", [](const Flt& f) { return V3(f.v_chief_N()); })
      .def_property_readonly("dcm_CN", [](const Flt& f) { return M3(f.dcm_CN()); })
      .def_property_readonly("predicted_r_TC_C", [](const Flt& f) { return V3(f.predicted_r_TC_C()); })
      .def_property_readonly("nis_bearing", [](const Flt& f) { return f.info().nis_bearing; })
      .def_property_readonly("nis_stereo", [](const Flt& f) { return f.info().nis_stereo; })
      .def_property_readonly("stereo_dof", [](const Flt& f) { return int(f.info().stereo_dof); })
      .def_property_readonly("bearing_iterations_used", [](const Flt& f) { return int(f.info().bearing_iterations); })
      .def_property_readonly("counters",
                             [](const Flt& f) {
                               const auto& i = f.info();
                               py::dict d;
                               d["steps"] = i.steps;
                               d["bearing_accepted"] = i.bearing_accepted;
                               d["bearing_rejected"] = i.bearing_rejected;
                               d["stereo_accepted"] = i.stereo_accepted;
                               d["stereo_rejected"] = i.stereo_rejected;
                               d["gate_releases"] = i.gate_releases;
                               return d;
                             })
      .def_static("discrete_model",
                  [](const V3& rc, double mu, double dt, double q) {
                    M6 Phi, Q;
                    Flt::discrete_model(rc, mu, dt, q, Phi, Q);
                    return py::make_tuple(Phi, Q);
                  },
                  py::arg("r_chief_N"), py::arg("mu"), py::arg("dt"), py::arg("q"),
                  "(Phi, Q) of eq 4 over dt [s] with G at r_chief_N and white-acceleration PSD q [m^2/s^3].");
}

}  // namespace py_bind
}  // namespace stereonav
