// Cortex-M7 link test: the Eigen-only flight core in a bare-metal image (float scalar), so that
// nothing platform-bound (exceptions, RTTI, heap, OS calls) creeps into the core unnoticed.
#include <cstdint>

#include "stereonav/geometry/measurement_model.hpp"
#include "stereonav/geometry/triangulation.hpp"
#include "stereonav/math/krylov.hpp"
#include "stereonav/math/mrp.hpp"
#include "stereonav/math/prng.hpp"

namespace {
// Inputs live in volatile storage so the compiler cannot fold the whole computation away.
volatile float g_in[8] = {1050.0f, 980.0f, 1020.0f, 0.1f, -0.2f, 0.05f, 1.0f, 0.3f};
volatile float g_out[8];
volatile std::int32_t g_fixed[3];
}  // namespace

int main() {
  using namespace stereonav;
  float in[8];
  for (int i = 0; i < 8; ++i) in[i] = g_in[i];
  StereoCamera<float> cam;
  cam.focal_px = 6909.0f;
  cam.cx_px = 1024.0f;
  cam.cy_px = 1024.0f;
  cam.baseline_m = 0.3f;
  Vec3<float> p;
  const Status s = triangulate_parallel(cam, Vec2<float>(in[0], in[1]),
                                        Vec2<float>(in[2], in[1]), p);
  Mat3<float> A;
  const Vec3<float> sigma(in[3], in[4], in[5]);
  (void)mrp_to_dcm(sigma, A);
  const Vec3<float> back = mrp_from_dcm(A);
  const Mat3<float> K = dcm_from_krylov(in[3], in[4], in[5]);
  Prng rng(42u);
  const float noise = rng.normal<float>();
  const Vec3<float> r2 = A * (p - Vec3<float>(in[6], in[7], 0.0f));
  float L = 0.0f;
  (void)unit_vector_cost(sigma, Vec3<float>(in[6], in[7], 0.0f), &p, &r2, 1, L);
  StereoCameraQ q;
  (void)quantise_camera(cam, q);
  PointQ16 pq;
  (void)triangulate_parallel_fixed(q, PixelQ8{268800, 250880}, 261120, pq);
  g_out[0] = p(0);
  g_out[1] = back(0);
  g_out[2] = K(0, 1);
  g_out[3] = noise;
  g_out[4] = L;
  g_out[5] = static_cast<float>(s == Status::kOk);
  g_fixed[0] = pq.x;
  return 0;
}
