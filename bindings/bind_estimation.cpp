// Bindings of flight/include/stereonav/estimation: the motion estimator and its batch runner.
#include <memory>
#include <vector>
#include <string>

#include "common.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/geometry/measurement_model.hpp"
#include "stereonav/math/mrp.hpp"

namespace stereonav {
namespace py_bind {

namespace {

using Cfg = EstimatorConfig<double>;
using Est = MotionEstimator<double>;
using Res = EstimateResult<double>;
using V2 = Vec2<double>;
using V3 = Vec3<double>;

EstimatorMethod parse_method(const std::string& m) {
  if (m == "fast") return EstimatorMethod::kFast;
  if (m == "paper") return EstimatorMethod::kPaper;
  throw py::value_error("method must be 'fast' or 'paper', got '" + m + "'");
}
std::string method_name(EstimatorMethod m) { return m == EstimatorMethod::kPaper ? "paper" : "fast"; }
DeStrategy parse_strategy(const std::string& s) {
  if (s == "rand1bin") return DeStrategy::kRand1Bin;
  if (s == "best1bin") return DeStrategy::kBest1Bin;
  throw py::value_error("de_strategy must be 'rand1bin' or 'best1bin', got '" + s + "'");
}

/// Python view of one result (numpy arrays sized to the call's N).
struct PyResult {
  Status status;
  V3 sigma, r_c;
  Mat6<double> covariance;
  std::uint32_t iterations, num_valid, num_inliers, consensus_inliers, hypotheses, inconsistent_samples;
  double cost, rms_residual_px;
  bool all_inlier_sample_drawn;
  py::array_t<bool> inliers;
};

void check_four(const Arr& a, const Arr& b, const Arr& c, const Arr& d) {
  const char* names[4] = {"uvL_t", "uvR_t", "uvL_t1", "uvR_t1"};
  const Arr* arrs[4] = {&a, &b, &c, &d};
  for (int k = 0; k < 4; ++k) {
    if (arrs[k]->ndim() != 2 || arrs[k]->shape(1) != 2)
      throw py::value_error(std::string(names[k]) + " must be an (N, 2) array");
    if (arrs[k]->shape(0) != a.shape(0))
      throw py::value_error("uvL_t, uvR_t, uvL_t1, uvR_t1 must have the same N (row i = the same landmark)");
  }
  if (a.shape(0) > static_cast<py::ssize_t>(cap::kMaxLandmarks))
    throw py::value_error("at most " + std::to_string(cap::kMaxLandmarks) + " landmarks per frame pair (got " +
                          std::to_string(a.shape(0)) + ")");
}

}  // namespace

void bind_estimation(py::module_& m) {
  py::class_<Cfg>(m, "EstimatorConfig",
                  "Configuration of MotionEstimator; every field has a working default.\n"
                  "method: 'fast' (3-point triad + LO-RANSAC + profile refinement) or 'paper' (RANSAC + DE on eq 13).")
      .def(py::init([](const std::string& method, std::uint32_t sample_size, std::uint32_t max_iterations,
                       double confidence, double inlier_threshold_px, double pixel_sigma_px, std::uint32_t min_inliers,
                       std::uint32_t refine_iterations, const std::string& refinement,
                       std::uint32_t bundle_iterations, std::uint32_t de_population, std::uint32_t de_generations,
                       double de_F, double de_CR, const std::string& de_strategy, std::uint32_t de_refine_generations,
                       double de_box_rotation_rad, double de_box_translation_m, bool use_previous_as_prior,
                       std::uint64_t seed, double min_inlier_ratio, std::uint32_t max_points) {
             Cfg c;
             c.method = parse_method(method);
             c.sample_size = sample_size;
             c.max_iterations = max_iterations;
             c.confidence = confidence;
             c.inlier_threshold_px = inlier_threshold_px;
             c.pixel_sigma_px = pixel_sigma_px;
             c.min_inliers = min_inliers;
             c.refine_iterations = refine_iterations;
             if (refinement == "bundle") c.refinement = Refinement::kBundle;
             else if (refinement == "weighted") c.refinement = Refinement::kWeighted;
             else if (refinement == "profile") c.refinement = Refinement::kProfile;
             else throw py::value_error("refinement must be 'bundle', 'profile' or 'weighted', got '" + refinement + "'");
             c.bundle_iterations = bundle_iterations;
             c.de.population = de_population;
             c.de.generations = de_generations;
             c.de.F = de_F;
             c.de.CR = de_CR;
             c.de.strategy = parse_strategy(de_strategy);
             c.de_refine_generations = de_refine_generations;
             c.de_box_rotation_rad = de_box_rotation_rad;
             c.de_box_translation_m = de_box_translation_m;
             c.use_previous_as_prior = use_previous_as_prior;
             c.seed = seed;
             c.min_inlier_ratio = min_inlier_ratio;
             c.max_points = max_points;
             const Status s = c.validate();
             if (!ok(s))
               throw py::value_error(std::string("EstimatorConfig: ") + to_string(s) +
                                     " (sample_size 3..20, max_iterations 1..1000, 0 < confidence <= 1, "
                                     "inlier_threshold_px and pixel_sigma_px in [1e-6, 1e4], min_inliers >= 3, de_population 4..64, "
                                     "de_generations 1..1000, 0 < F <= 2, 0 <= CR <= 1, 0 <= min_inlier_ratio <= 1, "
                                     "max_points up to " + std::to_string(cap::kMaxLandmarks) + ")");
             return c;
           }),
           py::kw_only(), py::arg("method") = "fast", py::arg("sample_size") = 3, py::arg("max_iterations") = 500,
           py::arg("confidence") = 0.999, py::arg("inlier_threshold_px") = 0.4, py::arg("pixel_sigma_px") = 0.1,
           py::arg("min_inliers") = 6, py::arg("refine_iterations") = 2, py::arg("refinement") = "profile",
           py::arg("bundle_iterations") = 2, py::arg("de_population") = 20,
           py::arg("de_generations") = 40, py::arg("de_F") = 0.7, py::arg("de_CR") = 0.9,
           py::arg("de_strategy") = "rand1bin", py::arg("de_refine_generations") = 60,
           py::arg("de_box_rotation_rad") = 0.05, py::arg("de_box_translation_m") = 0.5,
           py::arg("use_previous_as_prior") = true, py::arg("seed") = 1, py::arg("min_inlier_ratio") = 0.0,
           py::arg("max_points") = static_cast<std::uint32_t>(cap::kMaxLandmarks))
      .def_property_readonly("method", [](const Cfg& c) { return method_name(c.method); })
      .def_readonly("sample_size", &Cfg::sample_size)
      .def_readonly("max_iterations", &Cfg::max_iterations)
      .def_readonly("confidence", &Cfg::confidence)
      .def_readonly("inlier_threshold_px", &Cfg::inlier_threshold_px)
      .def_readonly("pixel_sigma_px", &Cfg::pixel_sigma_px)
      .def_readonly("min_inliers", &Cfg::min_inliers)
      .def_readonly("seed", &Cfg::seed)
      .def_readonly("min_inlier_ratio", &Cfg::min_inlier_ratio,
                    "lowest inlier share the RANSAC bound is sized for (0: no cap below max_iterations)")
      .def_readonly("max_points", &Cfg::max_points, "per-frame point budget (rows beyond it are not used)")
      .def_property_readonly("refinement", [](const Cfg& c) {
        return c.refinement == Refinement::kBundle ? "bundle" : c.refinement == Refinement::kProfile ? "profile" : "weighted";
      })
      .def_property_readonly("de_population", [](const Cfg& c) { return c.de.population; })
      .def_property_readonly("de_generations", [](const Cfg& c) { return c.de.generations; });

  py::class_<PyResult>(m, "EstimateResult", "Result of MotionEstimator.estimate (DESIGN.md section 3 convention).")
      .def_readonly("status", &PyResult::status)
      .def_readonly("sigma", &PyResult::sigma, "MRP of A (short set)")
      .def_readonly("r_c", &PyResult::r_c, "[m] offset of p_{t+1} = A(sigma)(p_t - r_c)")
      .def_readonly("covariance", &PyResult::covariance, "[rad^2, m^2] of (delta theta, r_c)")
      .def_readonly("iterations", &PyResult::iterations)
      .def_readonly("num_valid", &PyResult::num_valid)
      .def_readonly("num_inliers", &PyResult::num_inliers)
      .def_readonly("consensus_inliers", &PyResult::consensus_inliers, "inliers of the best RANSAC hypothesis")
      .def_readonly("hypotheses", &PyResult::hypotheses,
                    "samples fitted and scored (not counted: samples whose fit gave no model and, in the fast "
                    "method, samples refused by its rigidity pre-test, drawn inside the consensus its LO step "
                    "had fitted, or inconsistent_samples)")
      .def_readonly("inconsistent_samples", &PyResult::inconsistent_samples,
                    "fast method: samples fitted from the prior but not scored, their own weighted cost after "
                    "the fit beyond the sample-consistency bound")
      .def_readonly("cost", &PyResult::cost, "L of eq 13 over the inliers")
      .def_readonly("rms_residual_px", &PyResult::rms_residual_px)
      .def_readonly("all_inlier_sample_drawn", &PyResult::all_inlier_sample_drawn)
      .def_readonly("inliers", &PyResult::inliers)
      .def_property_readonly("ok", [](const PyResult& r) { return ok(r.status); });

  py::class_<Est, std::unique_ptr<Est>>(m, "MotionEstimator",
                                        "Robust frame-to-frame motion estimator of paper 000 (static storage).")
      .def(py::init([](const StereoCamera<double>& cam, const Cfg& cfg) {
             auto e = std::make_unique<Est>();
             throw_if_failed(e->configure(cam, cfg), "MotionEstimator");
             return e;
           }),
           py::arg("camera"), py::arg("config") = Cfg())
      .def("reset", &Est::reset, "Forget the prior (next estimate starts at zero motion) and re-seed.")
      .def("estimate",
           [](Est& e, const Arr& a, const Arr& b, const Arr& c, const Arr& d, py::object prior_sigma,
              py::object prior_r_c, py::object truth_inliers) {
             check_four(a, b, c, d);
             const std::size_t n = static_cast<std::size_t>(a.shape(0));
             auto fr = std::make_unique<PairRows>();
             fr->load(a, b, c, d, 0, n);
             V3 ps, pr;
             const V3* pps = nullptr;
             const V3* ppr = nullptr;
             if (!prior_sigma.is_none()) {
               Arr s = prior_sigma.cast<Arr>();
               check_shape(s, "prior_sigma", {3}, nullptr, false);
               ps = V3(s.data()[0], s.data()[1], s.data()[2]);
               pps = &ps;
             }
             if (!prior_r_c.is_none()) {
               Arr s = prior_r_c.cast<Arr>();
               check_shape(s, "prior_r_c", {3}, nullptr, false);
               pr = V3(s.data()[0], s.data()[1], s.data()[2]);
               ppr = &pr;
             }
             bool truth[cap::kMaxLandmarks];
             const bool* pt = nullptr;
             if (!truth_inliers.is_none()) {
               auto t = truth_inliers.cast<py::array_t<bool, py::array::c_style | py::array::forcecast>>();
               if (t.ndim() != 1 || t.shape(0) != a.shape(0)) throw py::value_error("truth_inliers must be (N,) bool");
               for (std::size_t i = 0; i < n; ++i) truth[i] = t.data()[i];
               pt = truth;
             }
             auto r = std::make_unique<Res>();
             {
               py::gil_scoped_release release;
               e.estimate(fr->l0, fr->r0, fr->l1, fr->r1, n, *r, pps, ppr, pt);
             }
             PyResult out{r->status, r->sigma, r->r_c, r->covariance, r->iterations, r->num_valid,
                          r->num_inliers, r->consensus_inliers, r->hypotheses, r->inconsistent_samples, r->cost,
                          r->rms_residual_px, r->all_inlier_sample_drawn,
                          py::array_t<bool>(static_cast<py::ssize_t>(n))};
             for (std::size_t i = 0; i < n; ++i) out.inliers.mutable_data()[i] = r->inliers[i];
             return out;
           },
           py::arg("uvL_t"), py::arg("uvR_t"), py::arg("uvL_t1"), py::arg("uvR_t1"), py::arg("prior_sigma") = py::none(),
           py::arg("prior_r_c") = py::none(), py::arg("truth_inliers") = py::none(),
           "Motion between frame t and t+1 from (N,2) pixel arrays (row i = one landmark in all four).");

  m.def("estimate_sequence",
        [](const StereoCamera<double>& cam, const Cfg& cfg, const Arr& a, const Arr& b, const Arr& c, const Arr& d,
           const Counts& count, py::object truth_inliers) {
          const auto [P, nmax] = check_sequence(a, b, c, d, count);
          const Mask truth = optional_mask(truth_inliers, P, nmax);
          const bool have_truth = !truth_inliers.is_none();
          auto est = std::make_unique<Est>();
          throw_if_failed(est->configure(cam, cfg), "estimate_sequence");
          py::array_t<std::uint8_t> st(P);
          py::array_t<double> sig({P, py::ssize_t(3)}), rc({P, py::ssize_t(3)}), cost(P), cov({P, py::ssize_t(6), py::ssize_t(6)});
          py::array_t<std::uint32_t> ninl(P), iters(P);
          py::array_t<bool> inl({P, nmax}), pure(P);
          auto fr = std::make_unique<PairRows>();
          auto r = std::make_unique<Res>();
          bool tbuf[cap::kMaxLandmarks];
          {
            py::gil_scoped_release release;
            for (py::ssize_t k = 0; k < P; ++k) {
              const std::size_t n = static_cast<std::size_t>(count.data()[k]);
              const std::size_t off = static_cast<std::size_t>(k * nmax * 2);
              fr->load(a, b, c, d, off, n);
              if (have_truth)
                for (std::size_t i = 0; i < n; ++i) tbuf[i] = truth.data()[k * nmax + static_cast<py::ssize_t>(i)];
              est->estimate(fr->l0, fr->r0, fr->l1, fr->r1, n, *r, nullptr, nullptr, have_truth ? tbuf : nullptr);
              st.mutable_data()[k] = static_cast<std::uint8_t>(r->status);
              const bool good = ok(r->status);
              for (int j = 0; j < 3; ++j) {
                sig.mutable_data()[3 * k + j] = good ? r->sigma(j) : std::nan("");
                rc.mutable_data()[3 * k + j] = good ? r->r_c(j) : std::nan("");
              }
              for (int i = 0; i < 6; ++i)
                for (int j = 0; j < 6; ++j) cov.mutable_data()[36 * k + 6 * i + j] = good ? r->covariance(i, j) : std::nan("");
              cost.mutable_data()[k] = good ? r->cost : std::nan("");
              ninl.mutable_data()[k] = r->num_inliers;
              iters.mutable_data()[k] = r->iterations;
              pure.mutable_data()[k] = r->all_inlier_sample_drawn;
              for (py::ssize_t i = 0; i < nmax; ++i)
                inl.mutable_data()[k * nmax + i] = i < static_cast<py::ssize_t>(n) && r->inliers[i];
            }
          }
          py::dict out;
          out["status"] = st;
          out["sigma"] = sig;
          out["r_c"] = rc;
          out["covariance"] = cov;
          out["cost"] = cost;
          out["num_inliers"] = ninl;
          out["iterations"] = iters;
          out["inliers"] = inl;
          out["all_inlier_sample_drawn"] = pure;
          return out;
        },
        py::arg("camera"), py::arg("config"), py::arg("uvL_t"), py::arg("uvR_t"), py::arg("uvL_t1"), py::arg("uvR_t1"),
        py::arg("count"), py::arg("truth_inliers") = py::none(),
        "Run one estimator over P frame pairs in C++ (padded (P,Nmax,2) arrays, count (P,)); the prior chains\n"
        "from pair to pair as in flight. Returns a dict of arrays: status, sigma, r_c, covariance, cost,\n"
        "num_inliers, iterations, inliers (P,Nmax), all_inlier_sample_drawn. Failed pairs are NaN.");
  m.def("de_minimize_unit_vector_cost",
        [](const Arr& p_t, const Arr& p_t1, const Arr& lo, const Arr& hi, std::uint32_t population,
           std::uint32_t generations, double F, double CR, const std::string& strategy, std::uint64_t seed) {
          check_shape(p_t, "p_t", {3}, nullptr, true);
          check_shape(p_t1, "p_t1", {3}, nullptr, true);
          check_shape(lo, "lo", {6}, nullptr, false);
          check_shape(hi, "hi", {6}, nullptr, false);
          if (p_t.ndim() != 2 || p_t1.ndim() != 2 || p_t.shape(0) != p_t1.shape(0) || p_t.shape(0) < 1 ||
              p_t.shape(0) > static_cast<py::ssize_t>(cap::kMaxLandmarks))
            throw py::value_error("p_t and p_t1 must be (N,3) with the same N, 1 <= N <= 256");
          const std::size_t n = static_cast<std::size_t>(p_t.shape(0));
          std::vector<V3> a(n), b(n);
          for (std::size_t i = 0; i < n; ++i) {
            a[i] = V3(p_t.data()[3 * i], p_t.data()[3 * i + 1], p_t.data()[3 * i + 2]);
            b[i] = V3(p_t1.data()[3 * i], p_t1.data()[3 * i + 1], p_t1.data()[3 * i + 2]);
          }
          DeConfig<double> cfg;
          cfg.population = population;
          cfg.generations = generations;
          cfg.F = F;
          cfg.CR = CR;
          cfg.strategy = parse_strategy(strategy);
          auto ws = std::make_unique<DeWorkspace<double>>();
          DeResult<double> res;
          Prng rng(seed);
          const V3* A0 = a.data();
          const V3* B0 = b.data();
          auto cost = [&](const double* x) {  // eq 13 over x = [sigma, r_c]
            return unit_vector_cost_unchecked<double>(V3(x[0], x[1], x[2]), V3(x[3], x[4], x[5]), A0, B0, nullptr, n);
          };
          Status st;
          {
            py::gil_scoped_release release;
            st = differential_evolution(cfg, 6, lo.data(), hi.data(), nullptr, rng, cost, *ws, res);
          }
          throw_if_failed(st, "de_minimize_unit_vector_cost");
          Vec6<double> x;
          for (int i = 0; i < 6; ++i) x(i) = res.x[i];
          return py::make_tuple(x, res.f, res.evaluations);
        },
        py::arg("p_t"), py::arg("p_t1"), py::arg("lo"), py::arg("hi"), py::arg("population") = 20,
        py::arg("generations") = 40, py::arg("F") = 0.7, py::arg("CR") = 0.9, py::arg("strategy") = "rand1bin",
        py::arg("seed") = 1,
        "The flight DE (fixed population, bounded box) minimising the unit-vector cost L of eq 13 over\n"
        "x = [sigma, r_c] in [lo, hi]; returns (x (6,), L, evaluations). For benchmarks against scipy.");
  m.def("ransac_iterations_needed", &ransac_iterations_needed<double>, py::arg("w"), py::arg("n"),
        py::arg("confidence"), py::arg("k_max"),
        "k = log(1 - c)/log(1 - w^n), clamped to [1, k_max] (paper 000 eq 16 with C(I,n)/C(T,n) ~ w^n).");
}

}  // namespace py_bind
}  // namespace stereonav
