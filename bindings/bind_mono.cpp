// Bindings of the paper 001 monocular pose (estimation/mono_pose.hpp) and the rigid-body
// prediction (dynamics/rigid_body.hpp), plus a whole-separation runner in C++ with the dynamics
// prior chained from frame to frame (no per-frame Python overhead).
#include <chrono>
#include <memory>
#include <string>

#include "common.hpp"
#include "stereonav/dynamics/rigid_body.hpp"
#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/geometry/stereo_camera.hpp"
#include "stereonav/math/krylov.hpp"

namespace stereonav {
namespace py_bind {

namespace {
using MCfg = MonoPoseConfig<double>;
using MEst = MonoPoseEstimator<double>;
using MRes = MonoPoseResult<double>;
using Body = RigidBodyParams<double>;
using V2 = Vec2<double>;
using V3 = Vec3<double>;
using M3 = Mat3<double>;

/// The estimator with the marker count the Python side needs for shape checks.
struct PyMono {
  MEst est;
  std::size_t n = 0;
};

V3 vec3(const Arr& a, const char* name) {
  check_shape(a, name, {3}, nullptr, false);
  return V3(a.data()[0], a.data()[1], a.data()[2]);
}

/// Copy an (N, 2) pixel array and an optional (N,) mask into fixed buffers.
void load_frame(const Arr& uv, const py::object& visible, std::size_t n, V2* out, bool* vis, bool& have_vis) {
  if (uv.ndim() != 2 || uv.shape(0) != static_cast<py::ssize_t>(n) || uv.shape(1) != 2)
    throw py::value_error("uv must have shape (" + std::to_string(n) + ", 2): one row per marker, in markers_B order");
  for (std::size_t i = 0; i < n; ++i) out[i] = V2(uv.data()[2 * i], uv.data()[2 * i + 1]);
  have_vis = !visible.is_none();
  if (have_vis) {
    Mask m = visible.cast<Mask>();
    if (m.ndim() != 1 || m.shape(0) != static_cast<py::ssize_t>(n))
      throw py::value_error("visible must be a (" + std::to_string(n) + ",) bool array");
    for (std::size_t i = 0; i < n; ++i) vis[i] = m.data()[i];
  }
}

MonoPositionMethod parse_position(const std::string& s) {
  if (s == "ls") return MonoPositionMethod::kLeastSquares;
  if (s == "eq6") return MonoPositionMethod::kEq6;
  throw py::value_error("position must be 'ls' or 'eq6', got '" + s + "'");
}
}  // namespace

void bind_mono(py::module_& m) {
  py::class_<MonoCamera<double>>(m, "MonoCamera", "Pinhole camera of paper 001 eq 4 (the stereo rig's left camera).")
      .def(py::init([](double focal_px, double cx_px, double cy_px) {
             MonoCamera<double> c;
             c.focal_px = focal_px;
             c.cx_px = cx_px;
             c.cy_px = cy_px;
             throw_if_failed(c.validate(), "MonoCamera (focal_px > 0, all finite)");
             return c;
           }),
           py::arg("focal_px"), py::arg("cx_px"), py::arg("cy_px"))
      .def_static("from_stereo",
                  [](const StereoCamera<double>& s) {
                    MonoCamera<double> c;
                    c.focal_px = s.focal_px;
                    c.cx_px = s.cx_px;
                    c.cy_px = s.cy_px;
                    return c;
                  },
                  py::arg("stereo"), "The left camera of a StereoCamera.")
      .def_readonly("focal_px", &MonoCamera<double>::focal_px)
      .def_readonly("cx_px", &MonoCamera<double>::cx_px)
      .def_readonly("cy_px", &MonoCamera<double>::cy_px)
      .def("project",
           [](const MonoCamera<double>& c, const Arr& p_C, double min_depth_m) {
             check_shape(p_C, "p_C", {3}, nullptr, true);
             const py::ssize_t n = p_C.ndim() == 1 ? 1 : p_C.shape(0);
             Arr out({n, static_cast<py::ssize_t>(2)});
             for (py::ssize_t i = 0; i < n; ++i) {
               V2 uv;
               const V3 p(p_C.data()[3 * i], p_C.data()[3 * i + 1], p_C.data()[3 * i + 2]);
               if (!ok(project_mono(c, p, min_depth_m, uv))) uv = V2(std::nan(""), std::nan(""));
               out.mutable_data()[2 * i] = uv(0);
               out.mutable_data()[2 * i + 1] = uv(1);
             }
             return out;
           },
           py::arg("p_C"), py::arg("min_depth_m") = 0.01,
           "Pixels (N, 2) of points p_C (N, 3) [m] (eq 4); NaN rows for points nearer than min_depth_m.");

  py::class_<MCfg>(m, "MonoPoseConfig", "Configuration of MonoPoseEstimator (docs/monopose.md).")
      .def(py::init([](std::uint32_t population, std::uint32_t generations, double F, double CR,
                       const std::string& strategy, double prior_half_width_rad, double target_rms_px,
                       double min_depth_m, const std::string& position, bool refine, std::uint64_t seed) {
             MCfg c;
             c.de.population = population;
             c.de.generations = generations;
             c.de.F = F;
             c.de.CR = CR;
             if (strategy == "rand1bin") c.de.strategy = DeStrategy::kRand1Bin;
             else if (strategy == "best1bin") c.de.strategy = DeStrategy::kBest1Bin;
             else throw py::value_error("strategy must be 'rand1bin' or 'best1bin', got '" + strategy + "'");
             c.prior_half_width_rad = prior_half_width_rad;
             c.target_rms_px = target_rms_px;
             c.min_depth_m = min_depth_m;
             c.position = parse_position(position);
             c.refine = refine;
             c.seed = seed;
             const Status s = c.validate();
             if (!ok(s))
               throw py::value_error(std::string("MonoPoseConfig: ") + to_string(s) + " (population 4.." +
                                     std::to_string(cap::kMaxDePopulation) + ", generations 1.." +
                                     std::to_string(cap::kMaxDeGenerations) +
                                     ", F in (0, 2], CR in [0, 1], 0 < prior_half_width_rad <= pi, "
                                     "target_rms_px >= 0, min_depth_m > 0)");
             return c;
           }),
           py::kw_only(), py::arg("population") = 30, py::arg("generations") = 100, py::arg("F") = 0.7,
           py::arg("CR") = 0.9, py::arg("strategy") = "rand1bin", py::arg("prior_half_width_rad") = 0.0872664626,
           py::arg("target_rms_px") = 0.0, py::arg("min_depth_m") = 0.01, py::arg("position") = "ls",
           py::arg("refine") = true, py::arg("seed") = 1)
      .def_property_readonly("population", [](const MCfg& c) { return c.de.population; })
      .def_property_readonly("generations", [](const MCfg& c) { return c.de.generations; })
      .def_readonly("prior_half_width_rad", &MCfg::prior_half_width_rad)
      .def_readonly("target_rms_px", &MCfg::target_rms_px)
      .def_readonly("refine", &MCfg::refine)
      .def_property_readonly("position",
                             [](const MCfg& c) { return c.position == MonoPositionMethod::kEq6 ? "eq6" : "ls"; });

  py::class_<MRes>(m, "MonoPoseResult", "Result of MonoPoseEstimator.estimate.")
      .def_readonly("status", &MRes::status)
      .def_readonly("krylov_rad", &MRes::krylov_rad, "(theta, psi, phi) [rad] of dcm_TC (paper 001 Krylov angles)")
      .def_readonly("dcm_TC", &MRes::dcm_TC, "v_T = dcm_TC v_C")
      .def_readonly("r_TC_C", &MRes::r_TC_C, "[m] centre of mass, camera frame (final)")
      .def_readonly("r_TC_C_eq6", &MRes::r_TC_C_eq6, "[m] eq 6 at the DE attitude")
      .def_readonly("r_TC_C_ls", &MRes::r_TC_C_ls, "[m] least squares at the DE attitude")
      .def_readonly("cost_px", &MRes::cost_px, "[px] Phi (eq 5) of the final pose")
      .def_readonly("cost_de_px", &MRes::cost_de_px, "[px] Phi at the end of the DE")
      .def_readonly("rms_px", &MRes::rms_px)
      .def_readonly("generations", &MRes::generations)
      .def_readonly("evaluations", &MRes::evaluations)
      .def_readonly("refine_iterations", &MRes::refine_iterations)
      .def_readonly("markers_used", &MRes::markers_used)
      .def_readonly("eq6_ok", &MRes::eq6_ok)
      .def_readonly("used_prior", &MRes::used_prior)
      .def_property_readonly("ok", [](const MRes& r) { return ok(r.status); });

  py::class_<PyMono, std::unique_ptr<PyMono>>(m, "MonoPoseEstimator",
                                              "Paper 001 monocular pose: DE on the Krylov angles, eq 6 / LS centre of mass.")
      .def(py::init([](const MonoCamera<double>& cam, const Arr& markers_B, const MCfg& cfg) {
             if (markers_B.ndim() != 2 || markers_B.shape(1) != 3)
               throw py::value_error("markers_B must be an (N, 3) array [m] (body frame, about the centre of mass)");
             const std::size_t n = static_cast<std::size_t>(markers_B.shape(0));
             if (n > cap::kMaxMarkers)
               throw py::value_error("at most " + std::to_string(cap::kMaxMarkers) + " markers (got " + std::to_string(n) + ")");
             V3 buf[cap::kMaxMarkers];
             for (std::size_t i = 0; i < n; ++i)
               buf[i] = V3(markers_B.data()[3 * i], markers_B.data()[3 * i + 1], markers_B.data()[3 * i + 2]);
             auto p = std::make_unique<PyMono>();
             throw_if_failed(p->est.configure(cam, buf, n, cfg), "MonoPoseEstimator (>= 3 finite markers)");
             p->n = n;
             return p;
           }),
           py::arg("camera"), py::arg("markers_B"), py::arg("config") = MCfg())
      .def_property_readonly("marker_count", [](const PyMono& p) { return p.n; })
      .def("estimate",
           [](PyMono& p, const Arr& uv, const py::object& prior, const py::object& visible) {
             V2 buf[cap::kMaxMarkers];
             bool vis[cap::kMaxMarkers];
             bool have_vis = false;
             load_frame(uv, visible, p.n, buf, vis, have_vis);
             V3 pr;
             if (!prior.is_none()) pr = vec3(prior.cast<Arr>(), "prior");
             MRes r;
             p.est.estimate(buf, have_vis ? vis : nullptr, prior.is_none() ? nullptr : &pr, r);
             return r;
           },
           py::arg("uv"), py::arg("prior") = py::none(), py::arg("visible") = py::none(),
           "Pose from marker pixels uv (N, 2); prior: Krylov angles (3,) [rad] of the initial guess "
           "(None: full search box); visible: (N,) bool (None: all). Check result.status.")
      .def_property_readonly("last_good", [](const PyMono& p) { return p.est.last_good(); });

  py::class_<Body>(m, "RigidBodyParams", "Mass properties and environment of the observed body (paper 001 eqs 1-2).")
      .def(py::init([](const Arr& inertia, double gg_rate2_s2, const Arr& r_hat_C, const Arr& omega_CN_C) {
             Body b;
             b.inertia_kgm2 = vec3(inertia, "inertia_kgm2");
             b.gg_rate2_s2 = gg_rate2_s2;
             b.r_hat_C = vec3(r_hat_C, "r_hat_C");
             b.omega_CN_C = vec3(omega_CN_C, "omega_CN_C");
             throw_if_failed(b.validate(), "RigidBodyParams (positive moments obeying the triangle inequality, "
                                           "gg_rate2_s2 = mu/R^3 >= 0, unit r_hat_C)");
             return b;
           }),
           py::arg("inertia_kgm2"), py::kw_only(), py::arg("gg_rate2_s2") = 0.0,
           py::arg("r_hat_C") = V3(0.0, 1.0, 0.0), py::arg("omega_CN_C") = V3(0.0, 0.0, 0.0))
      .def_readonly("inertia_kgm2", &Body::inertia_kgm2)
      .def_readonly("gg_rate2_s2", &Body::gg_rate2_s2)
      .def_readonly("r_hat_C", &Body::r_hat_C)
      .def_readonly("omega_CN_C", &Body::omega_CN_C);

  m.def("gravity_gradient_torque",
        [](const Body& b, const M3& dcm_TC) { return V3(gravity_gradient_torque(b, dcm_TC)); }, py::arg("params"),
        py::arg("dcm_TC"), "Gravity-gradient torque [N m] in T (paper 001, factor 3 mu/R^3 on every axis).");

  m.def("propagate_rigid_body",
        [](const Body& b, const M3& dcm_TC, const Arr& omega_TN_T, double dt_s, std::uint32_t steps) {
          RigidBodyState<double> s, e;
          s.dcm_TC = dcm_TC;
          s.omega_TN_T = vec3(omega_TN_T, "omega_TN_T");
          throw_if_failed(propagate_rk4(b, s, dt_s, steps, e), "propagate_rigid_body");
          return py::make_tuple(M3(e.dcm_TC), V3(e.omega_TN_T));
        },
        py::arg("params"), py::arg("dcm_TC"), py::arg("omega_TN_T"), py::arg("dt_s"), py::arg("steps") = 10,
        "RK4 of Euler's equations with GG torque and the relative kinematics (paper 001 eqs 1-2): "
        "(dcm_TC, omega_TN_T) after dt_s.");

  m.def("estimate_separation",
        [](PyMono& p, const Arr& uv, const py::object& visible, double dt_s, const Body& body, const Arr& omega0,
           const py::object& prior0, bool use_prior, std::uint32_t rk4_steps) {
          if (uv.ndim() != 3 || uv.shape(1) != static_cast<py::ssize_t>(p.n) || uv.shape(2) != 2)
            throw py::value_error("uv must have shape (K, " + std::to_string(p.n) + ", 2)");
          const py::ssize_t K = uv.shape(0);
          Mask vmask;
          if (!visible.is_none()) {
            vmask = visible.cast<Mask>();
            if (vmask.ndim() != 2 || vmask.shape(0) != K || vmask.shape(1) != static_cast<py::ssize_t>(p.n))
              throw py::value_error("visible must be (K, N) bool");
          }
          throw_if_failed(body.validate(), "estimate_separation: body");
          if (!(dt_s > 0.0) || !std::isfinite(dt_s)) throw py::value_error("dt_s must be > 0");
          if (rk4_steps < 1 || rk4_steps > cap::kMaxRk4Steps) throw py::value_error("rk4_steps outside 1..kMaxRk4Steps");
          RigidBodyState<double> state;
          state.omega_TN_T = vec3(omega0, "omega0_TN_T");
          bool have_prior = false;
          V3 prior = V3::Zero();
          if (!prior0.is_none()) {
            prior = vec3(prior0.cast<Arr>(), "prior0");
            state.dcm_TC = dcm_from_krylov(prior(0), prior(1), prior(2));
            have_prior = true;
          }
          py::array_t<int> status(K);
          Arr krylov({K, py::ssize_t(3)}), dcm({K, py::ssize_t(3), py::ssize_t(3)}), r({K, py::ssize_t(3)}),
              r6({K, py::ssize_t(3)}), rls({K, py::ssize_t(3)}), pri({K, py::ssize_t(3)}), cost(K), secs(K);
          py::array_t<std::uint32_t> gens(K), evals(K);
          py::array_t<bool> prior_used(K);
          {
            py::gil_scoped_release release;
            V2 buf[cap::kMaxMarkers];
            bool vis[cap::kMaxMarkers];
            for (py::ssize_t k = 0; k < K; ++k) {
              for (std::size_t i = 0; i < p.n; ++i) {
                buf[i] = V2(uv.data()[(k * p.n + i) * 2], uv.data()[(k * p.n + i) * 2 + 1]);
                vis[i] = vmask.size() == 0 ? true : vmask.data()[k * p.n + i];
              }
              const bool prior_on = use_prior && have_prior;
              MRes res;
              const auto t0 = std::chrono::steady_clock::now();
              p.est.estimate(buf, vis, prior_on ? &prior : nullptr, res);
              const auto t1 = std::chrono::steady_clock::now();
              if (ok(res.status)) state.dcm_TC = res.dcm_TC;  // the prior chain: last estimate + dynamics
              // Next frame's initial guess, paper 001 step 8 (eqs 1-2); on failure the chain
              // continues from the propagated state.
              RigidBodyState<double> next;
              Vec3<double> kp;
              if (ok(res.status) || have_prior) {
                if (ok(mono_predict(body, state, dt_s, rk4_steps, next, kp))) {
                  state = next;
                  prior = kp;
                  have_prior = true;
                }
              }
              status.mutable_data()[k] = static_cast<int>(res.status);
              for (int d = 0; d < 3; ++d) {
                krylov.mutable_data()[3 * k + d] = res.krylov_rad(d);
                r.mutable_data()[3 * k + d] = res.r_TC_C(d);
                r6.mutable_data()[3 * k + d] = res.r_TC_C_eq6(d);
                rls.mutable_data()[3 * k + d] = res.r_TC_C_ls(d);
                pri.mutable_data()[3 * k + d] = prior(d);
                for (int e = 0; e < 3; ++e) dcm.mutable_data()[9 * k + 3 * d + e] = res.dcm_TC(d, e);
              }
              cost.mutable_data()[k] = res.cost_px;
              gens.mutable_data()[k] = res.generations;
              evals.mutable_data()[k] = res.evaluations;
              prior_used.mutable_data()[k] = res.used_prior;
              secs.mutable_data()[k] = std::chrono::duration<double>(t1 - t0).count();
            }
          }
          py::dict out;
          out["status"] = status;
          out["krylov_rad"] = krylov;
          out["dcm_TC"] = dcm;
          out["r_TC_C"] = r;
          out["r_TC_C_eq6"] = r6;
          out["r_TC_C_ls"] = rls;
          out["next_prior_rad"] = pri;
          out["cost_px"] = cost;
          out["generations"] = gens;
          out["evaluations"] = evals;
          out["used_prior"] = prior_used;
          out["time_s"] = secs;
          return out;
        },
        py::arg("estimator"), py::arg("uv"), py::arg("visible") = py::none(), py::kw_only(), py::arg("dt_s"),
        py::arg("body"), py::arg("omega0_TN_T"), py::arg("prior0") = py::none(), py::arg("use_prior") = true,
        py::arg("rk4_steps") = 4,
        "Run a whole separation (K frames of (N, 2) marker pixels) in C++: frame k's prior is frame k-1's "
        "estimate propagated by RK4 of eqs 1-2 (omega from omega0_TN_T, propagated). prior0: Krylov angles of "
        "frame 0's guess (None: full search). Returns a dict of (K, ...) arrays; time_s is wall time per frame.");
}

}  // namespace py_bind
}  // namespace stereonav
