// Row-wise NCC stereo matching (see stereo_match.hpp). Bounded loops: patch <= (2*10+1)^2 pixels,
// window <= cap::kMaxDisparitySearchPx candidates; the scores live on the stack.
#include "stereonav/vision/stereo_match.hpp"

#include <cmath>

namespace stereonav {
namespace vision {

namespace {

/// Sums of the template: n, sum t, sum t^2 (exact, integers).
struct PatchSums {
  std::int64_t n = 0, s = 0, s2 = 0;
};

PatchSums template_sums(const GrayView& img, int u, int v, int h) {
  PatchSums p;
  for (int dv = -h; dv <= h; ++dv)
    for (int du = -h; du <= h; ++du) {
      const std::int64_t t = img.at(u + du, v + dv);
      p.s += t;
      p.s2 += t * t;
      ++p.n;
    }
  return p;
}

/// Zero-mean NCC of the src patch at (us, v) against the dst patch at (ud, v):
/// (n sum tr - sum t sum r) / sqrt((n sum t^2 - (sum t)^2)(n sum r^2 - (sum r)^2)).
float ncc_at(const GrayView& src, const GrayView& dst, int us, int ud, int v, int h, const PatchSums& t) {
  std::int64_t sr = 0, sr2 = 0, str = 0;
  for (int dv = -h; dv <= h; ++dv) {
    const std::uint8_t* a = src.data + static_cast<long>(v + dv) * src.stride + us - h;
    const std::uint8_t* b = dst.data + static_cast<long>(v + dv) * dst.stride + ud - h;
    for (int k = 0; k <= 2 * h; ++k) {
      const std::int64_t r = b[k];
      sr += r;
      sr2 += r * r;
      str += r * a[k];
    }
  }
  const double num = static_cast<double>(t.n * str - t.s * sr);
  const double vt = static_cast<double>(t.n * t.s2 - t.s * t.s);
  const double vr = static_cast<double>(t.n * sr2 - sr * sr);
  if (!(vr > 0.0) || !(vt > 0.0)) return -1.0f;
  return static_cast<float>(num / std::sqrt(vt * vr));
}

bool inside(const GrayView& img, int u, int v, int h) {
  return u - h >= 0 && u + h < img.width && v - h >= 0 && v + h < img.height;
}

}  // namespace

Status match_along_row(const GrayView& src, const GrayView& dst, int u, int v, int d_min, int d_max, int sign,
                       const RowMatchConfig& cfg, RowMatch* out) {
  const int h = cfg.patch_half_px;
  if (out == nullptr || src.data == nullptr || dst.data == nullptr || (sign != 1 && sign != -1) || h < 1 ||
      h > static_cast<int>(cap::kMaxPatchHalfPx) || d_max < d_min ||
      d_max - d_min + 1 > static_cast<int>(cap::kMaxDisparitySearchPx) || src.height != dst.height)
    return Status::kInvalidArgument;
  if (!inside(src, u, v, h)) return Status::kOutOfRange;
  // Clip the window to candidates whose patch lies inside dst.
  int lo = d_min, hi = d_max;
  while (lo <= hi && !inside(dst, u - sign * lo, v, h)) ++lo;   // bounded by the window width
  while (hi >= lo && !inside(dst, u - sign * hi, v, h)) --hi;
  if (hi - lo < 2) return Status::kOutOfRange;
  const PatchSums t = template_sums(src, u, v, h);
  const double var_t = static_cast<double>(t.n * t.s2 - t.s * t.s) / static_cast<double>(t.n * t.n);
  if (!(std::sqrt(var_t > 0.0 ? var_t : 0.0) >= static_cast<double>(cfg.min_texture_dn))) return Status::kDegenerate;
  float scores[cap::kMaxDisparitySearchPx];
  int best = 0;
  for (int j = 0; j <= hi - lo; ++j) {
    scores[j] = ncc_at(src, dst, u, u - sign * (lo + j), v, h, t);
    if (scores[j] > scores[best]) best = j;
  }
  float second = -1.0f;
  for (int j = 0; j <= hi - lo; ++j)
    if ((j < best - 1 || j > best + 1) && scores[j] > second) second = scores[j];
  out->ncc = scores[best];
  out->second = second;
  // Sub-pixel disparity: vertex of the parabola through the three scores around the peak.
  float off = 0.0f;
  if (best > 0 && best < hi - lo) {
    const float a = scores[best - 1], b = scores[best], c = scores[best + 1];
    const float den = a - 2.0f * b + c;
    if (den < 0.0f) off = 0.5f * (a - c) / den;
    if (off > 0.5f) off = 0.5f;
    if (off < -0.5f) off = -0.5f;
  }
  out->u_px = static_cast<float>(u) - static_cast<float>(sign) * (static_cast<float>(lo + best) + off);
  if (!(scores[best] >= cfg.ncc_min)) return Status::kRejected;
  if (!((1.0f - scores[best]) <= cfg.uniqueness * (1.0f - second))) return Status::kRejected;
  return Status::kOk;
}

}  // namespace vision
}  // namespace stereonav
