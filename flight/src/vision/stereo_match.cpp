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
  // Candidate columns c = c_lo .. c_hi (ascending) in dst; d = sign * (u - c).
  const int c_a = u - sign * lo, c_b = u - sign * hi;
  const int c_lo = c_a < c_b ? c_a : c_b;
  const int n = (hi - lo) + 1, w = n + 2 * h;  // candidates; strip width
  // Per candidate: sum r, sum r^2 (sliding column sums) and sum t r (row by row, contiguous in
  // the candidate index so that the compiler vectorises it). Integers: 21^2 * 255^2 < 2^31.
  std::int32_t col_s[cap::kMaxDisparitySearchPx + 2 * cap::kMaxPatchHalfPx] = {};
  std::int32_t col_s2[cap::kMaxDisparitySearchPx + 2 * cap::kMaxPatchHalfPx] = {};
  std::int32_t str[cap::kMaxDisparitySearchPx] = {};
  for (int dv = -h; dv <= h; ++dv) {
    const std::uint8_t* a = src.data + static_cast<long>(v + dv) * src.stride + (u - h);
    const std::uint8_t* b = dst.data + static_cast<long>(v + dv) * dst.stride + (c_lo - h);
    for (int x = 0; x < w; ++x) {
      const std::int32_t r = b[x];
      col_s[x] += r;
      col_s2[x] += r * r;
    }
    for (int k = 0; k <= 2 * h; ++k) {
      const std::int32_t tk = a[k];
      const std::uint8_t* bk = b + k;
      for (int j = 0; j < n; ++j) str[j] += tk * static_cast<std::int32_t>(bk[j]);
    }
  }
  float scores[cap::kMaxDisparitySearchPx];
  std::int64_t sr = 0, sr2 = 0;
  for (int k = 0; k < 2 * h; ++k) {
    sr += col_s[k];
    sr2 += col_s2[k];
  }
  const double vt = static_cast<double>(t.n * t.s2 - t.s * t.s);
  int best = 0;
  for (int j = 0; j < n; ++j) {
    sr += col_s[j + 2 * h];
    sr2 += col_s2[j + 2 * h];
    // Zero-mean NCC: (n sum tr - sum t sum r) / sqrt((n sum t^2 - (sum t)^2)(n sum r^2 - (sum r)^2)).
    const double num = static_cast<double>(t.n * str[j] - t.s * sr);
    const double vr = static_cast<double>(t.n * sr2 - sr * sr);
    scores[j] = (vr > 0.0) ? static_cast<float>(num / std::sqrt(vt * vr)) : -1.0f;
    if (scores[j] > scores[best]) best = j;
    sr -= col_s[j];
    sr2 -= col_s2[j];
  }
  float second = -1.0f;
  for (int j = 0; j < n; ++j)
    if ((j < best - 1 || j > best + 1) && scores[j] > second) second = scores[j];
  out->ncc = scores[best];
  out->second = second;
  // Sub-pixel peak: vertex of the parabola through the three scores around it (in columns).
  float off = 0.0f;
  if (best > 0 && best < n - 1) {
    const float a = scores[best - 1], b = scores[best], c = scores[best + 1];
    const float den = a - 2.0f * b + c;
    if (den < 0.0f) off = 0.5f * (a - c) / den;
    if (off > 0.5f) off = 0.5f;
    if (off < -0.5f) off = -0.5f;
  }
  out->u_px = static_cast<float>(c_lo + best) + off;
  if (!(scores[best] >= cfg.ncc_min)) return Status::kRejected;
  if (!((1.0f - scores[best]) <= cfg.uniqueness * (1.0f - second))) return Status::kRejected;
  return Status::kOk;
}

}  // namespace vision
}  // namespace stereonav
