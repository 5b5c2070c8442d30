// libFuzzer harness: MotionTracker::update over a sequence of up to 64 increments decoded from the
// input bytes: good increments of a constant tumble, failed ones, increments with NaN/Inf/huge
// sigma, r_c or covariance, indefinite covariances, and times that stall, go backwards, jump or
// are not finite; with any valid key-frame spacing and noise settings. Properties checked after
// every update:
//  * the state never holds a NaN or Inf (rate, attitude, centroid and their covariances);
//  * a time that is not finite, not increasing or after a gap > max_gap_s is refused (kBadTime) and changes nothing; any
//    other time advances the frame count and the clock;
//  * a returned kOk means the rate update was accepted (accepted count grows by one);
//  * the confidence stays in [0, 1].
#include <cstdint>
#include <cstdio>
#include <cstring>

#include "fuzz_input.hpp"
#include "stereonav/estimation/motion_tracker.hpp"

using namespace stereonav;
using stereonav::fuzz::FuzzInput;

namespace {

bool state_finite(const TrackerState<double>& s) {
  return all_finite(s.omega_TC_C) && all_finite(s.omega_cov) && all_finite(s.sigma_acc) &&
         all_finite(s.r_centroid_C) && all_finite(s.v_centroid_C) && all_finite(s.centroid_cov) &&
         std::isfinite(s.t_s) && std::isfinite(s.confidence) && std::isfinite(s.last_rate_nis);
}

TrackerConfig<double> config(FuzzInput& in) {
  TrackerConfig<double> c;
  c.dt_s = in.coin(8) ? in.value(1e-3, 10.0) : 0.1;
  c.key_frame_spacing = in.coin(8) ? in.u32() % 40 : in.in(1, 8);
  if (in.coin(4)) c.omega_noise = in.value(0.0, 1e-3);
  if (in.coin(4)) c.accel_noise = in.value(0.0, 1e-2);
  if (in.coin(4)) c.gate_chi2 = in.value(0.0, 100.0);
  if (in.coin(4)) c.min_increment_snr = in.value(0.0, 10.0);
  if (in.coin(8)) c.initial_omega_sigma = in.value(0.0, 1.0);
  if (in.coin(8)) c.max_gap_s = in.value(0.0, 4000.0);
  return c;
}

EstimateResult<double> increment(FuzzInput& in, const TrackerConfig<double>& c) {
  EstimateResult<double> r;
  r.status = in.coin(6) ? static_cast<Status>(in.in(1, 14)) : Status::kOk;
  const double dt = c.dt_s * c.key_frame_spacing;
  const Vec3<double> omega(0.0, 0.07, 0.07);  // [rad/s] the debris tumble
  r.sigma = MotionTracker<double>::increment_from_rate(omega, dt);
  for (int k = 0; k < 3; ++k) r.sigma(k) += in.value(-1e-3, 1e-3) * (in.coin(2) ? 1.0 : 0.0);
  r.r_c << in.value(-1.0, 1.0), in.value(-1.0, 1.0), in.value(-1.0, 1.0);
  r.centroid_t1_C << in.value(5.0, 80.0), in.value(-5.0, 5.0), in.value(-5.0, 5.0);
  const double s2 = in.coin(8) ? in.value(-1e-6, 1e-6) : 1e-6;
  r.covariance = Mat6<double>::Identity() * s2;
  if (in.coin(8)) r.covariance(in.u8() % 6, in.u8() % 6) = in.value(-1.0, 1.0);  // maybe indefinite
  r.centroid_cov = Mat3<double>::Identity() * (in.coin(8) ? in.value(-1e-3, 1e-3) : 1e-4);
  r.num_inliers = in.in(0, 100);
  return r;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static MotionTracker<double> tracker;
  FuzzInput in(data, size);
  const TrackerConfig<double> cfg = config(in);
  const Status cs = tracker.configure(cfg);
  if (!ok(cs)) {
    STEREONAV_FUZZ_CHECK(cs == cfg.validate());
    return 0;
  }
  double t = 0.0;
  const std::uint32_t steps = in.in(1, 64);
  for (std::uint32_t k = 0; k < steps && in.remaining() > 0; ++k) {
    switch (in.u8() % 16) {
      case 0: t = in.edge(); break;                  // NaN, Inf, 0, huge
      case 1: t -= in.uniform(0.0, 1.0); break;      // backwards
      case 2: break;                                 // stalled (dt = 0)
      case 3: t += in.value(0.0, 1e6); break;        // a jump (or anything)
      default: t += cfg.dt_s; break;
    }
    const EstimateResult<double> inc = increment(in, cfg);
    const TrackerState<double> before = tracker.state();
    const Status st = tracker.update(inc, t);
    const TrackerState<double>& after = tracker.state();
    if (!state_finite(after))
      std::fprintf(stderr, "t=%g st=%d: omega %d cov %d sigma_acc %d r %d v %d ccov %d conf %d nis %d | inc st %d sig %g cov00 %g\n",
                   t, static_cast<int>(st), all_finite(after.omega_TC_C), all_finite(after.omega_cov),
                   all_finite(after.sigma_acc), all_finite(after.r_centroid_C), all_finite(after.v_centroid_C),
                   all_finite(after.centroid_cov), std::isfinite(after.confidence), std::isfinite(after.last_rate_nis),
                   static_cast<int>(inc.status), inc.sigma.norm(), inc.covariance(0, 0));
    STEREONAV_FUZZ_CHECK(state_finite(after));
    STEREONAV_FUZZ_CHECK(after.confidence >= 0.0 && after.confidence <= 1.0);
    // A time that is not finite or does not increase is refused and changes nothing. (kBadTime
    // can also be an increment's own status, passed through: the time decides, not the code.)
    const bool time_bad = !std::isfinite(t) || (before.frames > 0 && (!(t > before.t_s) || !(t - before.t_s <= cfg.max_gap_s)));
    if (time_bad) {
      STEREONAV_FUZZ_CHECK(st == Status::kBadTime);
      STEREONAV_FUZZ_CHECK(after.frames == before.frames && after.t_s == before.t_s &&
                           after.omega_TC_C == before.omega_TC_C && after.sigma_acc == before.sigma_acc);
    } else {
      STEREONAV_FUZZ_CHECK(after.frames == before.frames + 1 && after.t_s == t);
    }
    if (ok(st)) STEREONAV_FUZZ_CHECK(after.accepted == before.accepted + 1);
    if (!std::isfinite(t)) t = after.t_s;  // continue from the last good time
  }
  return 0;
}
