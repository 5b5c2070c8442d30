// libFuzzer harness: the triangulation entry points (paper 000 eqs 2-9, floating and fixed point)
// fed from arbitrary bytes. Properties checked on every input:
//  * a call returns a status and never crashes (ASan/UBSan watch memory and undefined behaviour);
//  * kOk implies a finite point in front of the camera (x > 0 for the parallel rig);
//  * a failed call leaves its output untouched (the documented contract);
//  * the batch form agrees bit for bit with the single-point form, point by point.
#include <cstdint>
#include <cstring>

#include "fuzz_input.hpp"
#include "stereonav/config/capacities.hpp"
#include "stereonav/geometry/triangulation.hpp"

using namespace stereonav;
using stereonav::fuzz::FuzzInput;

namespace {

constexpr std::size_t kMaxPoints = 16;  // per input; the batch capacity is checked separately

StereoCamera<double> camera(FuzzInput& in) {
  StereoCamera<double> c;
  c.focal_px = in.value(50.0, 20000.0);
  c.cx_px = in.value(0.0, 4096.0);
  c.cy_px = in.value(0.0, 4096.0);
  c.baseline_m = in.value(0.01, 2.0);
  return c;
}

void check_parallel(const StereoCamera<double>& cam, FuzzInput& in) {
  const std::size_t n = in.in(0, kMaxPoints);
  Vec2<double> l[kMaxPoints], r[kMaxPoints];
  for (std::size_t i = 0; i < n; ++i) {
    const double u = in.value(0.0, 4096.0), v = in.value(0.0, 4096.0);
    l[i] << u, v;
    r[i] << (in.coin(3) ? in.value(-100.0, 4096.0) : u - in.value(0.0, 400.0)), v;
  }
  Vec3<double> pts[kMaxPoints];
  Status st[kMaxPoints];
  const Status batch = triangulate_parallel_batch(cam, l, r, n, pts, st);
  STEREONAV_FUZZ_CHECK(ok(batch) || batch == cam.validate());
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3<double> sentinel(1.5, -2.5, 3.5);
    Vec3<double> p = sentinel;
    const Status s = triangulate_parallel(cam, l[i], r[i], p);
    if (ok(s)) {
      STEREONAV_FUZZ_CHECK(all_finite(p) && p(0) > 0.0);
    } else {
      STEREONAV_FUZZ_CHECK(p == sentinel);
    }
    if (ok(batch)) {
      STEREONAV_FUZZ_CHECK(st[i] == s);
      if (ok(s)) STEREONAV_FUZZ_CHECK(std::memcmp(pts[i].data(), p.data(), sizeof(double) * 3) == 0);
    }
  }
  // Over capacity: refused, never written past.
  if (in.coin(8)) {
    static Vec2<double> big_l[cap::kMaxLandmarks + 1], big_r[cap::kMaxLandmarks + 1];
    static Vec3<double> big_p[cap::kMaxLandmarks + 1];
    static Status big_s[cap::kMaxLandmarks + 1];
    STEREONAV_FUZZ_CHECK(triangulate_parallel_batch(cam, big_l, big_r, cap::kMaxLandmarks + 1, big_p, big_s) ==
                         Status::kCapacityExceeded);
  }
}

void check_general(FuzzInput& in) {
  PhotoCamera<double> c1, c2;
  c1.C = image_orientation_matrix(in.value(-0.3, 0.3), in.value(1.2, 1.9), in.value(-0.3, 0.3));
  c2.C = image_orientation_matrix(in.value(-0.3, 0.3), in.value(1.2, 1.9), in.value(-0.3, 0.3));
  c1.focal_px = in.value(50.0, 20000.0);
  c2.focal_px = in.value(50.0, 20000.0);
  c1.cx_px = in.value(0.0, 4096.0);
  c1.cy_px = in.value(0.0, 4096.0);
  c2.cx_px = in.value(0.0, 4096.0);
  c2.cy_px = in.value(0.0, 4096.0);
  c2.centre_m << in.value(-1.0, 1.0), in.value(-1.0, 1.0), in.value(-1.0, 1.0);
  const Vec2<double> a(in.value(0.0, 4096.0), in.value(0.0, 4096.0));
  const Vec2<double> b(in.value(0.0, 4096.0), in.value(0.0, 4096.0));
  const Vec3<double> sentinel(7.0, 8.0, 9.0);
  Vec3<double> p = sentinel;
  const Status s = triangulate_general(c1, c2, a, b, p);
  if (ok(s)) {
    STEREONAV_FUZZ_CHECK(all_finite(p));
  } else {
    STEREONAV_FUZZ_CHECK(p == sentinel);
  }
}

void check_fixed(const StereoCamera<double>& cam, FuzzInput& in) {
  StereoCameraQ q;
  if (in.coin(4)) {  // raw fixed-point camera words
    q.focal_q8 = static_cast<std::int32_t>(in.u32());
    q.cx_q8 = static_cast<std::int32_t>(in.u32());
    q.cy_q8 = static_cast<std::int32_t>(in.u32());
    q.baseline_q16 = static_cast<std::int32_t>(in.u32());
  } else if (!ok(quantise_camera(cam, q))) {
    return;
  }
  const std::size_t n = in.in(0, kMaxPoints);
  PixelQ8 l[kMaxPoints];
  std::int32_t ur[kMaxPoints];
  for (std::size_t i = 0; i < n; ++i) {
    l[i].u = static_cast<std::int32_t>(in.u32());
    l[i].v = static_cast<std::int32_t>(in.u32());
    ur[i] = static_cast<std::int32_t>(in.coin(2) ? in.u32() : static_cast<std::uint32_t>(l[i].u) - in.in(0, 1 << 17));
  }
  PointQ16 pts[kMaxPoints];
  Status st[kMaxPoints];
  const Status batch = triangulate_parallel_fixed_batch(q, l, ur, n, pts, st);
  for (std::size_t i = 0; ok(batch) && i < n; ++i) {
    PointQ16 p;
    p.x = 11;
    const Status s = triangulate_parallel_fixed(q, l[i], ur[i], p);
    STEREONAV_FUZZ_CHECK(s == st[i]);
    if (ok(s)) {
      STEREONAV_FUZZ_CHECK(p.x == pts[i].x && p.y == pts[i].y && p.z == pts[i].z && p.x >= 0);  // x can round to 0
    } else {
      STEREONAV_FUZZ_CHECK(p.x == 11);
    }
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  const StereoCamera<double> cam = camera(in);
  switch (in.u8() % 3) {
    case 0: check_parallel(cam, in); break;
    case 1: check_general(in); break;
    default: check_fixed(cam, in); break;
  }
  return 0;
}
