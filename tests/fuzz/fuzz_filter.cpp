// libFuzzer harness: the paper 002 relative-navigation filter (RelativeNavFilter) --
// configure, initialise, then up to 48 byte-chosen calls of predict, update_bearing,
// update_stereo, set_chief and set_attitude. Configurations mostly paper 002's formation camera,
// sometimes with a field out of range, NaN or raw bits; initial covariances sometimes indefinite,
// asymmetric, huge or tiny; steps dt that are zero, negative, NaN, huge or denormal; pixels near
// the predicted target (so that updates are taken) or with NaN/Inf/huge coordinates, zero or
// negative disparity, gated outliers. Byte 0 = "default" everywhere, so short inputs are nominal
// runs (tests/fuzz/make_seeds.py writes such seeds). Properties checked after every call:
//  * configure returns what RelativeNavConfig::validate says;
//  * the state x and covariance P are always finite, and P symmetric positive definite once
//    initialised;
//  * a call that does not return kOk leaves x and P bit for bit as they were;
//  * kOk from predict counts one step; the info's last_* status is the returned one;
//  * a second filter fed the same calls holds the same bits (determinism).
#include <Eigen/Cholesky>
#include <cstdint>
#include <cstring>

#include "fuzz_input.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"

using namespace stereonav;
using stereonav::fuzz::FuzzInput;

namespace {

// 1 in n, with byte 0 meaning "no" (so that zero bytes decode to the nominal run).
bool rare(FuzzInput& in, int n) { return in.u8() % n == static_cast<unsigned>(n - 1); }

RelativeNavConfig<double> config(FuzzInput& in) {
  RelativeNavConfig<double> c;
  c.camera.focal_px = 125e-3 / 7.4e-6;  // paper 002: f = 12.5 cm, 7.4 um pixels, B = 1 m
  c.camera.cx_px = 1023.5;
  c.camera.cy_px = 1023.5;
  c.camera.baseline_m = 1.0;
  if (!rare(in, 4)) return c;
  switch (in.u8() % 12) {
    case 0: c.camera.focal_px = in.value(0.0, 1e5); break;
    case 1: c.camera.baseline_m = in.value(-1.0, 10.0); break;
    case 2: c.pixel_sigma_px = in.value(0.0, 5.0); break;
    case 3: c.match_sigma_px = in.value(0.0, 5.0); break;
    case 4: c.accel_psd = in.value(-1e-10, 1e-6); break;
    case 5: c.max_substep_s = in.value(0.0, 100.0); break;
    case 6: c.gate_bearing_chi2 = in.value(0.0, 100.0); break;
    case 7: c.gate_depth_chi2 = in.value(0.0, 100.0); break;
    case 8: c.bearing_iterations = in.u32() % (cap::kMaxFilterIterations + 3); break;
    case 9: c.max_depth_rel_sigma = in.value(0.0, 1.0); break;
    case 10: c.stereo_model = static_cast<StereoModel>(in.u8() % 3); break;
    default: c.r_camera_C(in.u8() % 3) = in.value(-1.0, 1.0); break;
  }
  return c;
}

Mat6<double> initial_covariance(FuzzInput& in) {
  Mat6<double> P = Mat6<double>::Zero();
  P.topLeftCorner<3, 3>() = Mat3<double>::Identity() * 49.0;
  P.bottomRightCorner<3, 3>() = Mat3<double>::Identity() * 0.04;
  if (!rare(in, 4)) return P;
  switch (in.u8() % 5) {
    case 0: P(in.u8() % 6, in.u8() % 6) = in.value(-100.0, 100.0); break;  // maybe asymmetric/indefinite
    case 1: P *= in.value(1e-300, 1e300); break;                            // tiny or huge
    case 2: P(in.u8() % 6, in.u8() % 6) = in.edge(); break;
    case 3: {
      const int i = in.u8() % 6, j = in.u8() % 6;
      const double v = in.value(-10.0, 10.0);
      P(i, j) += v;
      if (i != j) P(j, i) += v;  // symmetric, maybe indefinite
      break;
    }
    default: P *= 1e307; break;  // at the edge of the double range: the prediction overflows
  }
  return P;
}

// The pixels of the filter's predicted target (no noise), or zeros when it is behind the camera.
void predicted_pixels(const RelativeNavFilter<double>& f, const RelativeNavConfig<double>& c, Vec2<double>& l,
                      Vec2<double>& r) {
  const Vec3<double> p = f.predicted_r_TC_C();
  if (!(p(0) > 1e-3) || !all_finite(p)) {
    l.setZero();
    r.setZero();
    return;
  }
  l << c.camera.cx_px + c.camera.focal_px * p(1) / p(0), c.camera.cy_px + c.camera.focal_px * p(2) / p(0);
  r << l(0) - c.camera.focal_px * c.camera.baseline_m / p(0), l(1);
}

// A pixel offset: mostly a few px (taken), sometimes an outlier, an edge value or raw bits.
double pixel_offset(FuzzInput& in) {
  if (!rare(in, 4)) return in.uniform(-3.0, 3.0);
  return in.value(-1e5, 1e5);
}

bool spd(const Mat6<double>& P) { return Eigen::LLT<Mat6<double>>(P).info() == Eigen::Success; }

bool same_bits(const RelativeNavFilter<double>& a, const RelativeNavFilter<double>& b) {
  return std::memcmp(a.x().data(), b.x().data(), sizeof(double) * 6) == 0 &&
         std::memcmp(a.P().data(), b.P().data(), sizeof(double) * 36) == 0;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static RelativeNavFilter<double> f, g;  // g: the determinism twin
  FuzzInput in(data, size);
  const RelativeNavConfig<double> cfg = config(in);
  const Status cs = f.configure(cfg);
  STEREONAV_FUZZ_CHECK(cs == cfg.validate());
  STEREONAV_FUZZ_CHECK(g.configure(cfg) == cs);
  if (!ok(cs)) return 0;
  Vec6<double> x0;
  x0 << 100.0 + in.uniform(-10.0, 10.0), in.uniform(-5.0, 5.0), in.uniform(-5.0, 5.0), in.uniform(-0.1, 0.1),
      in.uniform(-0.1, 0.1), in.uniform(-0.1, 0.1);
  if (rare(in, 8)) x0(in.u8() % 6) = in.value(-1e6, 1e6);
  const Mat6<double> P0 = initial_covariance(in);
  const Vec3<double> rc(1.2e7, -1.4e7, 7.0e6), vc(2500, 2800, 1400);  // paper 002's MEO chief
  const Status is = f.initialise(x0, P0, rc, vc, Mat3<double>::Identity());
  STEREONAV_FUZZ_CHECK(g.initialise(x0, P0, rc, vc, Mat3<double>::Identity()) == is);
  STEREONAV_FUZZ_CHECK(all_finite(f.x()) && all_finite(f.P()));
  if (!ok(is)) {
    STEREONAV_FUZZ_CHECK(!f.initialised());
    return 0;
  }
  STEREONAV_FUZZ_CHECK(spd(f.P()));
  const std::uint32_t calls = 1 + in.u8() % 48;
  for (std::uint32_t k = 0; k < calls && in.remaining() > 0; ++k) {
    const Vec6<double> x = f.x();
    const Mat6<double> P = f.P();
    const std::uint32_t steps = f.info().steps;
    Vec2<double> l, r;
    predicted_pixels(f, cfg, l, r);
    Status st = Status::kOk, st2 = Status::kOk;
    const std::uint8_t op = in.u8() % 16;
    if (op < 5) {  // predict: mostly 1 s, sometimes anything
      double dt = 1.0;
      if (rare(in, 4)) dt = (in.u8() % 2) ? in.edge() : in.value(-10.0, 2000.0);
      st = f.predict(dt);
      st2 = g.predict(dt);
      STEREONAV_FUZZ_CHECK(f.info().last_predict == st);
      STEREONAV_FUZZ_CHECK(f.info().steps == steps + (ok(st) ? 1u : 0u));
      if (!(dt > 0.0)) STEREONAV_FUZZ_CHECK(st == Status::kBadTime);
    } else if (op < 10) {  // step 1: the line of sight
      const Vec2<double> uv = l + Vec2<double>(pixel_offset(in), pixel_offset(in));
      st = f.update_bearing(uv);
      st2 = g.update_bearing(uv);
      STEREONAV_FUZZ_CHECK(f.info().last_bearing == st);
      if (!all_finite(uv)) STEREONAV_FUZZ_CHECK(st == Status::kNonFinite);
    } else if (op < 14) {  // step 2: stereo, with the bearing's left pixel (decorrelated) or another
      const Vec2<double> ul = (op == 13) ? l + Vec2<double>(pixel_offset(in), pixel_offset(in)) : l;
      Vec2<double> ur = r + Vec2<double>(pixel_offset(in), 0.0);
      if (rare(in, 8)) ur(0) = ul(0) + in.uniform(-2.0, 2.0) * in.uniform(0.0, 1.0);  // ~zero or negative disparity
      st = f.update_stereo(ul, ur);
      st2 = g.update_stereo(ul, ur);
      STEREONAV_FUZZ_CHECK(f.info().last_stereo == st);
    } else if (op == 14) {  // a new chief fix (the state does not change)
      Vec3<double> r2 = rc, v2 = vc;
      if (rare(in, 2)) r2(in.u8() % 3) = in.value(-1e8, 1e8);
      if (rare(in, 4)) v2(in.u8() % 3) = in.value(-1e4, 1e4);
      st = f.set_chief(r2, v2);
      st2 = g.set_chief(r2, v2);
      STEREONAV_FUZZ_CHECK(f.x() == x && f.P() == P);
    } else {  // a new attitude: a small rotation, or garbage
      Mat3<double> A = Mat3<double>::Identity();
      if (rare(in, 2)) {
        A(in.u8() % 3, in.u8() % 3) = in.value(-2.0, 2.0);
      } else {
        const double a = in.uniform(-0.05, 0.05);
        A << std::cos(a), -std::sin(a), 0, std::sin(a), std::cos(a), 0, 0, 0, 1;
      }
      st = f.set_attitude(A);
      st2 = g.set_attitude(A);
      STEREONAV_FUZZ_CHECK(f.x() == x && f.P() == P);
    }
    STEREONAV_FUZZ_CHECK(st == st2);
    STEREONAV_FUZZ_CHECK(all_finite(f.x()) && all_finite(f.P()));
    STEREONAV_FUZZ_CHECK(spd(f.P()));
    if (!ok(st)) STEREONAV_FUZZ_CHECK(f.x() == x && f.P() == P);  // state kept, bit for bit
    STEREONAV_FUZZ_CHECK(same_bits(f, g));
  }
  return 0;
}
