// Bindings of the motion tracker and the whole-sequence runner (estimator + tracker in C++).
#include <memory>
#include <string>

#include "common.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"

namespace stereonav {
namespace py_bind {

namespace {
using TCfg = TrackerConfig<double>;
using Trk = MotionTracker<double>;
using V2 = Vec2<double>;
using V3 = Vec3<double>;

}  // namespace

void bind_tracker(py::module_& m) {
  py::class_<TCfg>(m, "TrackerConfig", "Configuration of MotionTracker (constant-rate tumble, key frames).")
      .def(py::init([](double dt_s, std::uint32_t key_frame_spacing, double omega_noise, double accel_noise,
                       double centroid_bias_sigma_m, double gate_chi2, double initial_omega_sigma,
                       double initial_velocity_sigma, double min_increment_snr, double max_gap_s) {
             TCfg c;
             c.dt_s = dt_s;
             c.key_frame_spacing = key_frame_spacing;
             c.omega_noise = omega_noise;
             c.accel_noise = accel_noise;
             c.centroid_bias_sigma_m = centroid_bias_sigma_m;
             c.gate_chi2 = gate_chi2;
             c.initial_omega_sigma = initial_omega_sigma;
             c.initial_velocity_sigma = initial_velocity_sigma;
             c.min_increment_snr = min_increment_snr;
             c.max_gap_s = max_gap_s;
             const Status s = c.validate();
             if (!ok(s))
               throw py::value_error(std::string("TrackerConfig: ") + to_string(s) +
                                     " (dt_s > 0, key_frame_spacing 1.." + std::to_string(cap::kMaxKeyFrameSpacing) +
                                     ", noises >= 0, gate and initial sigmas > 0, dt_s * key_frame_spacing <= max_gap_s <= " +
                                     std::to_string(static_cast<int>(kMaxTrackerGapS)) + " s)");
             return c;
           }),
           py::kw_only(), py::arg("dt_s") = 0.1, py::arg("key_frame_spacing") = 1, py::arg("omega_noise") = 1e-7,
           py::arg("accel_noise") = 1e-6, py::arg("centroid_bias_sigma_m") = 0.05, py::arg("gate_chi2") = 16.27,
           py::arg("initial_omega_sigma") = 0.2, py::arg("initial_velocity_sigma") = 1.0,
           py::arg("min_increment_snr") = 3.0, py::arg("max_gap_s") = 10.0)
      .def_readonly("dt_s", &TCfg::dt_s)
      .def_readonly("key_frame_spacing", &TCfg::key_frame_spacing)
      .def_readonly("max_gap_s", &TCfg::max_gap_s, "[s] longest propagated frame gap");

  py::class_<TrackerState<double>>(m, "TrackerState", "Tracker output after the last update.")
      .def_readonly("status", &TrackerState<double>::status)
      .def_readonly("frames", &TrackerState<double>::frames)
      .def_readonly("accepted", &TrackerState<double>::accepted)
      .def_readonly("rejected", &TrackerState<double>::rejected)
      .def_readonly("weak", &TrackerState<double>::weak)
      .def_readonly("omega_TC_C", &TrackerState<double>::omega_TC_C, "[rad/s]")
      .def_readonly("omega_cov", &TrackerState<double>::omega_cov, "[rad^2/s^2]")
      .def_readonly("sigma_acc", &TrackerState<double>::sigma_acc, "attitude since frame 0 (MRP)")
      .def_readonly("r_centroid_C", &TrackerState<double>::r_centroid_C, "[m]")
      .def_readonly("v_centroid_C", &TrackerState<double>::v_centroid_C, "[m/s]")
      .def_readonly("centroid_cov", &TrackerState<double>::centroid_cov)
      .def_readonly("last_rate_nis", &TrackerState<double>::last_rate_nis)
      .def_readonly("confidence", &TrackerState<double>::confidence);

  py::class_<Trk, std::unique_ptr<Trk>>(m, "MotionTracker",
                                        "Composes increments (MRP), estimates omega (constant) and the centroid.")
      .def(py::init([](const TCfg& c) {
             auto t = std::make_unique<Trk>();
             throw_if_failed(t->configure(c), "MotionTracker");
             return t;
           }),
           py::arg("config") = TCfg())
      .def("reset", &Trk::reset)
      .def_property_readonly("state", &Trk::state)
      .def("predict_increment",
           [](const Trk& t) -> py::object {
             V3 s, r;
             if (!t.predict_increment(s, r)) return py::none();
             return py::make_tuple(s, r);
           },
           "(sigma, r_c) of the next increment under the constant-rate model, or None before it is known.")
      .def_static("rate_from_increment", &Trk::rate_from_increment, py::arg("sigma"), py::arg("dt"),
                  "omega_TC_C [rad/s] of an increment's MRP over dt [s].");

  m.def("track_sequence",
        [](const StereoCamera<double>& cam, const EstimatorConfig<double>& ecfg, const TCfg& tcfg, const Arr& a,
           const Arr& b, const Arr& c, const Arr& d, const Counts& count,
           const Arr& t, bool tracker_prior, py::object truth_inliers) {
          const auto [P, nmax] = check_sequence(a, b, c, d, count);
          if (t.ndim() != 1 || t.shape(0) != P) throw py::value_error("t must be (P,): the time of each pair's later frame");
          const Mask truth = optional_mask(truth_inliers, P, nmax);
          const bool have_truth = !truth_inliers.is_none();
          auto est = std::make_unique<MotionEstimator<double>>();
          throw_if_failed(est->configure(cam, ecfg), "track_sequence: estimator");
          py::array_t<bool> inl({P, nmax}), pure(P);
          bool tbuf[cap::kMaxLandmarks];
          auto trk = std::make_unique<Trk>();
          throw_if_failed(trk->configure(tcfg), "track_sequence: tracker");
          py::array_t<std::uint8_t> st(P), tst(P);
          py::array_t<double> sig({P, py::ssize_t(3)}), rc({P, py::ssize_t(3)}), rot_sd(P), om({P, py::ssize_t(3)}),
              om_sd(P), cen({P, py::ssize_t(3)}), vel({P, py::ssize_t(3)}), cen_sd(P), acc({P, py::ssize_t(3)}), conf(P);
          py::array_t<std::uint32_t> ninl(P), iters(P);
          auto buf = std::make_unique<PairRows>();
          auto r = std::make_unique<EstimateResult<double>>();
          {
            py::gil_scoped_release release;
            for (py::ssize_t k = 0; k < P; ++k) {
              const std::size_t n = static_cast<std::size_t>(count.data()[k]);
              const std::size_t off = static_cast<std::size_t>(k * nmax * 2);
              buf->load(a, b, c, d, off, n);
              V3 ps, pr;
              const bool have = tracker_prior && trk->predict_increment(ps, pr);
              if (have_truth)
                for (std::size_t i = 0; i < n; ++i) tbuf[i] = truth.data()[k * nmax + static_cast<py::ssize_t>(i)];
              est->estimate(buf->l0, buf->r0, buf->l1, buf->r1, n, *r, have ? &ps : nullptr, have ? &pr : nullptr,
                            have_truth ? tbuf : nullptr);
              for (py::ssize_t i = 0; i < nmax; ++i)
                inl.mutable_data()[k * nmax + i] = i < static_cast<py::ssize_t>(n) && r->inliers[i];
              pure.mutable_data()[k] = r->all_inlier_sample_drawn;
              const Status ts = trk->update(*r, t.data()[k]);
              const auto& S = trk->state();
              const bool good = ok(r->status);
              st.mutable_data()[k] = static_cast<std::uint8_t>(r->status);
              tst.mutable_data()[k] = static_cast<std::uint8_t>(ts);
              for (int j = 0; j < 3; ++j) {
                sig.mutable_data()[3 * k + j] = good ? r->sigma(j) : std::nan("");
                rc.mutable_data()[3 * k + j] = good ? r->r_c(j) : std::nan("");
                om.mutable_data()[3 * k + j] = S.omega_TC_C(j);
                cen.mutable_data()[3 * k + j] = S.centroid_initialised ? S.r_centroid_C(j) : std::nan("");
                vel.mutable_data()[3 * k + j] = S.centroid_initialised ? S.v_centroid_C(j) : std::nan("");
                acc.mutable_data()[3 * k + j] = S.sigma_acc(j);
              }
              rot_sd.mutable_data()[k] = good ? std::sqrt(r->covariance.topLeftCorner<3, 3>().trace()) : std::nan("");
              om_sd.mutable_data()[k] = std::sqrt(S.omega_cov.trace());
              cen_sd.mutable_data()[k] = S.centroid_initialised ? std::sqrt(S.centroid_cov.topLeftCorner<3, 3>().trace()) : std::nan("");
              conf.mutable_data()[k] = S.confidence;
              ninl.mutable_data()[k] = r->num_inliers;
              iters.mutable_data()[k] = r->iterations;
            }
          }
          py::dict out;
          out["status"] = st;
          out["tracker_status"] = tst;
          out["sigma"] = sig;
          out["r_c"] = rc;
          out["rot_sigma_rad"] = rot_sd;
          out["omega_TC_C"] = om;
          out["omega_sigma"] = om_sd;
          out["centroid_C"] = cen;
          out["centroid_velocity_C"] = vel;
          out["centroid_sigma_m"] = cen_sd;
          out["sigma_acc"] = acc;
          out["confidence"] = conf;
          out["num_inliers"] = ninl;
          out["iterations"] = iters;
          out["inliers"] = inl;
          out["all_inlier_sample_drawn"] = pure;
          return out;
        },
        py::arg("camera"), py::arg("estimator_config"), py::arg("tracker_config"), py::arg("uvL_t"), py::arg("uvR_t"),
        py::arg("uvL_t1"), py::arg("uvR_t1"), py::arg("count"), py::arg("t"), py::arg("tracker_prior") = true, py::arg("truth_inliers") = py::none(),
        "Estimator + tracker over P frame pairs in C++ (the flight pipeline's measurement path). t (P,) [s] is\n"
        "the time of each pair's later frame. With tracker_prior the constant-rate prediction seeds each\n"
        "estimate. Returns a dict of per-pair arrays (increments, omega [rad/s], centroid [m], sigmas).");
}

}  // namespace py_bind
}  // namespace stereonav
