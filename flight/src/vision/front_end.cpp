// The image front-end (front_end.hpp; method and bounds in docs/frontend.md).
// Exceptions: OpenCV reports failures with cv::Exception; process() catches everything at its
// boundary and returns a Status, so no exception leaves this library.
#include "stereonav/vision/front_end.hpp"

#include <algorithm>
#include <cmath>
#include <exception>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace stereonav {
namespace vision {

namespace {

constexpr int kMinImageSidePx = 32;  // smaller images cannot hold a KLT window and a patch

cv::Mat header(const GrayView& g) {
  return cv::Mat(g.height, g.width, CV_8UC1, const_cast<std::uint8_t*>(g.data), static_cast<std::size_t>(g.stride));
}

cv::Mat points_header(cv::Point2f* p, std::uint32_t n) { return cv::Mat(static_cast<int>(n), 1, CV_32FC2, p); }

bool odd_in(int x, int lo, int hi) { return x >= lo && x <= hi && (x % 2) == 1; }

bool positive_finite(double x) { return std::isfinite(x) && x > 0.0; }

Status check_config(const FrontEndConfig& c) {
  if (c.max_features < 1 || c.max_features > cap::kMaxFeatures) return Status::kCapacityExceeded;
  if (c.min_features < 1 || c.min_features > c.max_features) return Status::kInvalidArgument;
  if (!(c.quality_level > 0.0 && c.quality_level <= 1.0)) return Status::kInvalidArgument;
  if (!(std::isfinite(c.min_distance_px) && c.min_distance_px >= 0.0 && c.min_distance_px <= 64.0))
    return Status::kInvalidArgument;
  if (!odd_in(c.block_size_px, 3, 11) || c.subpix_half_px < 1 || c.subpix_half_px > 5) return Status::kInvalidArgument;
  if (c.roi_threshold_dn < 0 || c.roi_threshold_dn > 254 || c.roi_margin_px < 0 || c.roi_margin_px > 256)
    return Status::kInvalidArgument;
  if (!positive_finite(c.min_range_m) || !positive_finite(c.max_range_m) || !(c.min_range_m < c.max_range_m))
    return Status::kInvalidArgument;
  if (c.disparity_margin_px < 0 || c.disparity_margin_px > 64) return Status::kInvalidArgument;
  if (c.match.patch_half_px < 1 || c.match.patch_half_px > static_cast<int>(cap::kMaxPatchHalfPx))
    return Status::kInvalidArgument;
  if (!(c.match.ncc_min > -1.0f && c.match.ncc_min <= 1.0f) || !(c.match.uniqueness > 0.0f && c.match.uniqueness <= 1.0f) ||
      !(c.match.min_texture_dn >= 0.0f && std::isfinite(c.match.min_texture_dn)))
    return Status::kInvalidArgument;
  if (!positive_finite(c.lr_tolerance_px) || !positive_finite(c.subpix_max_shift_px) ||
      !positive_finite(c.fb_tolerance_px) || !positive_finite(c.row_tolerance_px) || !positive_finite(c.klt_epsilon_px))
    return Status::kInvalidArgument;
  if (!odd_in(c.klt_window_px, 5, 31) || c.klt_levels < 0 || c.klt_levels > static_cast<int>(cap::kMaxPyramidLevels) - 1 ||
      c.klt_iterations < 1 || c.klt_iterations > 100)
    return Status::kInvalidArgument;
  const bool no_size = c.image_width_px == 0 && c.image_height_px == 0;
  const bool size_ok = c.image_width_px >= kMinImageSidePx && c.image_height_px >= kMinImageSidePx;
  if (!no_size && !size_ok) return Status::kInvalidArgument;
  if (c.image_width_px > static_cast<int>(cap::kMaxImageWidthPx) ||
      c.image_height_px > static_cast<int>(cap::kMaxImageHeightPx))
    return Status::kCapacityExceeded;
  return Status::kOk;
}

Status check_view(const GrayView& g) {
  if (g.data == nullptr || g.width < kMinImageSidePx || g.height < kMinImageSidePx || g.stride < g.width)
    return Status::kInvalidArgument;
  if (g.width > static_cast<int>(cap::kMaxImageWidthPx) || g.height > static_cast<int>(cap::kMaxImageHeightPx))
    return Status::kCapacityExceeded;
  return Status::kOk;
}

cv::TermCriteria subpix_criteria() { return {cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 20, 0.01}; }

}  // namespace

FrontEnd::FrontEnd() {
  for (int s = 0; s < 2; ++s) {
    pyr_prev_[s].reserve(2 * cap::kMaxPyramidLevels + 2);
    pyr_cur_[s].reserve(2 * cap::kMaxPyramidLevels + 2);
  }
}

Status FrontEnd::configure(const StereoCamera<double>& camera, const FrontEndConfig& config) {
  try {
    configured_ = false;
    reset();
    const Status sc = camera.validate();
    if (!ok(sc)) return sc;
    const Status s = check_config(config);
    if (!ok(s)) return s;
    // Disparity window from the range interval: d = f B / x (paper 000 eq 8).
    const double fb = camera.focal_px * camera.baseline_m;
    const double dlo = std::floor(fb / config.max_range_m) - config.disparity_margin_px;
    const double dhi = std::ceil(fb / config.min_range_m) + config.disparity_margin_px;
    const int dmin = static_cast<int>(std::max(1.0, dlo));
    if (!(dhi - dmin + 1 <= static_cast<double>(cap::kMaxDisparitySearchPx))) return Status::kOutOfRange;
    d_min_ = dmin;
    d_max_ = static_cast<int>(dhi);
    cam_ = camera;
    cfg_ = config;
    size_ = cv::Size(0, 0);
    if (config.image_width_px > 0) {  // preallocate the pyramids and the eigenvalue image now
      const cv::Mat zero = cv::Mat::zeros(config.image_height_px, config.image_width_px, CV_8UC1);
      const Status sp = prepare_pyramids(zero, zero);
      if (!ok(sp)) return sp;
      have_prev_ = false;
    }
    configured_ = true;
    return Status::kOk;
  } catch (const std::exception&) {
    configured_ = false;
    return Status::kInvalidArgument;
  }
}

void FrontEnd::reset() {
  have_prev_ = false;
  n_prev_ = 0;
  n_cur_ = 0;
}

FrameResult FrontEnd::process(const GrayView& left, const GrayView& right, double origin_u_px, double origin_v_px) {
  FrameResult r;
  counters_ = FrameCounters{};
  try {
    r = process_unchecked(left, right, origin_u_px, origin_v_px);
  } catch (const cv::Exception&) {
    r = FrameResult{};
    r.status = Status::kInvalidArgument;
  } catch (const std::exception&) {  // std::bad_alloc from a (documented) OpenCV allocation
    r = FrameResult{};
    r.status = Status::kCapacityExceeded;
  } catch (...) {
    r = FrameResult{};
    r.status = Status::kInvalidArgument;
  }
  if (!ok(r.status)) {
    r.count = 0;
    if (r.status != Status::kTooFewPoints) reset();
  }
  return r;
}

FrameResult FrontEnd::process_unchecked(const GrayView& left, const GrayView& right, double ou, double ov) {
  FrameResult r;
  if (!configured_) return r;  // kNotInitialised
  Status s = check_view(left);
  if (ok(s)) s = check_view(right);
  if (ok(s) && (left.width != right.width || left.height != right.height)) s = Status::kInvalidArgument;
  if (ok(s) && (!std::isfinite(ou) || !std::isfinite(ov))) s = Status::kNonFinite;
  if (!ok(s)) {
    r.status = s;
    return r;
  }
  const cv::Mat L = header(left), R = header(right);
  s = prepare_pyramids(L, R);
  if (!ok(s)) {
    r.status = s;
    return r;
  }
  // Features of this frame: ROI, corners, stereo matches.
  r.roi = find_roi(L);
  const std::uint32_t nd = (r.roi.w > 0 && r.roi.h > 0) ? detect(L, r.roi) : 0u;
  r.num_detected = nd;
  const std::uint32_t ns = stereo_match(L, R, nd);
  r.num_stereo = ns;
  if (ns < cfg_.min_features) {
    // Blank, saturated, target out of view or too few features: no correspondences, no track.
    r.status = Status::kTooFewPoints;
    have_prev_ = false;
    n_cur_ = 0;
    return r;
  }
  // Link the previous frame's stereo features to this frame.
  r.linked = have_prev_;
  std::uint32_t nc = 0;
  if (have_prev_) {
    nc = link_previous(ou, ov);
    r.num_tracked = nc;
  }
  r.count = nc;
  r.status = (have_prev_ && nc < cfg_.min_features) ? Status::kTooFewPoints : Status::kOk;
  if (!ok(r.status)) r.count = 0;
  // This frame becomes the previous one: features (image and sensor pixels), pyramids, origin.
  n_cur_ = ns;
  for (std::uint32_t i = 0; i < ns; ++i) {
    prevL_[i] = stL_[i];
    prevR_[i] = stR_[i];
    featL_[i] = Vec2<double>(stL_[i].x + ou, stL_[i].y + ov);
    featR_[i] = Vec2<double>(stR_[i].x + ou, stL_[i].y + ov);
  }
  n_prev_ = ns;
  std::swap(pyr_prev_[0], pyr_cur_[0]);
  std::swap(pyr_prev_[1], pyr_cur_[1]);
  prev_ou_ = ou;
  prev_ov_ = ov;
  have_prev_ = true;
  return r;
}

// Pyramids with derivatives (buildOpticalFlowPyramid) into the current-frame buffers; a change of
// image size reallocates them (and the eigenvalue image) and drops the previous frame.
Status FrontEnd::prepare_pyramids(const cv::Mat& left, const cv::Mat& right) {
  if (left.size() != size_) {
    have_prev_ = false;
    n_prev_ = 0;
    size_ = left.size();
    eig_.create(size_, CV_32FC1);
    for (int s = 0; s < 2; ++s) {  // allocate both generations at the new size
      pyr_prev_[s].clear();
      pyr_cur_[s].clear();
      cv::buildOpticalFlowPyramid(left, pyr_prev_[s], cv::Size(cfg_.klt_window_px, cfg_.klt_window_px),
                                  cfg_.klt_levels, true, cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT, false);
    }
  }
  const cv::Size win(cfg_.klt_window_px, cfg_.klt_window_px);
  cv::buildOpticalFlowPyramid(left, pyr_cur_[0], win, cfg_.klt_levels, true, cv::BORDER_REFLECT_101,
                              cv::BORDER_CONSTANT, false);
  cv::buildOpticalFlowPyramid(right, pyr_cur_[1], win, cfg_.klt_levels, true, cv::BORDER_REFLECT_101,
                              cv::BORDER_CONSTANT, false);
  return Status::kOk;
}

// ROI: bounding box of the pixels brighter than the threshold (every second row and column),
// grown by the margin and clipped to the image; empty (w = 0) when no pixel qualifies.
Roi FrontEnd::find_roi(const cv::Mat& img) const {
  Roi roi;
  if (!cfg_.auto_roi) {
    roi.w = img.cols;
    roi.h = img.rows;
    return roi;
  }
  int umin = img.cols, umax = -1, vmin = img.rows, vmax = -1;
  const int thr = cfg_.roi_threshold_dn;
  for (int v = 0; v < img.rows; v += 2) {
    const std::uint8_t* row = img.ptr<std::uint8_t>(v);
    for (int u = 0; u < img.cols; u += 2) {
      if (row[u] > thr) {
        umin = std::min(umin, u);
        umax = std::max(umax, u);
        vmin = std::min(vmin, v);
        vmax = std::max(vmax, v);
      }
    }
  }
  if (umax < 0) return roi;
  const int m = cfg_.roi_margin_px + 1;
  roi.u0 = std::max(0, umin - m);
  roi.v0 = std::max(0, vmin - m);
  roi.w = std::min(img.cols, umax + m + 1) - roi.u0;
  roi.h = std::min(img.rows, vmax + m + 1) - roi.v0;
  return roi;
}

// Shi-Tomasi corners (min eigenvalue of the structure tensor, cv::cornerMinEigenVal) in the ROI:
// 3x3 local maxima above quality_level * max, the strongest cap::kMaxCornerCandidates kept in a
// fixed min-heap, then accepted strongest-first at min_distance_px spacing, up to max_features;
// finally cv::cornerSubPix. Returns the number of corners in detL_.
std::uint32_t FrontEnd::detect(const cv::Mat& img, const Roi& roi) {
  const cv::Rect rect(roi.u0, roi.v0, roi.w, roi.h);
  cv::Mat eig = eig_(rect);
  cv::cornerMinEigenVal(img(rect), eig, cfg_.block_size_px, 3, cv::BORDER_REPLICATE);
  double maxv = 0.0;
  cv::minMaxLoc(eig, nullptr, &maxv);
  if (!(maxv > 1e-7)) return 0;
  const float thr = static_cast<float>(cfg_.quality_level * maxv);
  // Keep corners clear of the image border (KLT window, NCC patch, sub-pixel window).
  const int border = std::max({cfg_.klt_window_px / 2, cfg_.match.patch_half_px, cfg_.subpix_half_px}) + 2;
  const int u_lo = std::max(1, border - roi.u0), u_hi = std::min(roi.w - 1, img.cols - border - roi.u0);
  const int v_lo = std::max(1, border - roi.v0), v_hi = std::min(roi.h - 1, img.rows - border - roi.v0);
  std::size_t nc = 0;
  auto greater = [](const Candidate& a, const Candidate& b) { return a.score > b.score; };  // min-heap
  for (int v = v_lo; v < v_hi; ++v) {
    const float* up = eig.ptr<float>(v - 1);
    const float* row = eig.ptr<float>(v);
    const float* dn = eig.ptr<float>(v + 1);
    for (int u = u_lo; u < u_hi; ++u) {
      const float e = row[u];
      if (e < thr || e < row[u - 1] || e < row[u + 1] || e < up[u - 1] || e < up[u] || e < up[u + 1] ||
          e < dn[u - 1] || e < dn[u] || e < dn[u + 1])
        continue;
      if (nc < cand_.size()) {
        cand_[nc++] = Candidate{e, u + roi.u0, v + roi.v0};
        std::push_heap(cand_.begin(), cand_.begin() + static_cast<long>(nc), greater);
      } else if (e > cand_[0].score) {
        std::pop_heap(cand_.begin(), cand_.end(), greater);
        cand_[nc - 1] = Candidate{e, u + roi.u0, v + roi.v0};
        std::push_heap(cand_.begin(), cand_.end(), greater);
      }
    }
  }
  std::sort_heap(cand_.begin(), cand_.begin() + static_cast<long>(nc), greater);  // strongest first
  const float d2 = static_cast<float>(cfg_.min_distance_px * cfg_.min_distance_px);
  std::uint32_t n = 0;
  for (std::size_t k = 0; k < nc && n < cfg_.max_features; ++k) {
    bool far = true;
    for (std::uint32_t j = 0; j < n && far; ++j) {
      const float du = detL_[j].x - static_cast<float>(cand_[k].u), dv = detL_[j].y - static_cast<float>(cand_[k].v);
      far = du * du + dv * dv >= d2;
    }
    if (far) detL_[n++] = cv::Point2f(static_cast<float>(cand_[k].u), static_cast<float>(cand_[k].v));
  }
  refine(img, detL_.data(), n);
  return n;
}

// Sub-pixel corner refinement (cv::cornerSubPix, in place on a header over the fixed buffer).
void FrontEnd::refine(const cv::Mat& img, cv::Point2f* pts, std::uint32_t n) {
  if (n == 0) return;
  cv::Mat m = points_header(pts, n);
  cv::cornerSubPix(img, m, cv::Size(cfg_.subpix_half_px, cfg_.subpix_half_px), cv::Size(-1, -1), subpix_criteria());
}

// Stereo matches of the n detections (detL_) along their rows: NCC over the disparity window with
// the uniqueness test and a parabolic sub-pixel peak, the left-right check (the right patch
// searched back along the row must land on the left point), then cornerSubPix in the right image
// (a match it moves by more than subpix_max_shift_px is dropped). Pairs go to stL_/stR_.
std::uint32_t FrontEnd::stereo_match(const cv::Mat& left, const cv::Mat& right, std::uint32_t n) {
  const GrayView gl{left.ptr<std::uint8_t>(0), left.cols, left.rows, static_cast<int>(left.step[0])};
  const GrayView gr{right.ptr<std::uint8_t>(0), right.cols, right.rows, static_cast<int>(right.step[0])};
  std::uint32_t m = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    const float u = detL_[i].x, v = detL_[i].y;
    const int ui = static_cast<int>(std::lround(u)), vi = static_cast<int>(std::lround(v));
    RowMatch fw, bw;
    const Status s = match_along_row(gl, gr, ui, vi, d_min_, d_max_, +1, cfg_.match, &fw);
    if (!ok(s)) {
      if (s == Status::kDegenerate) ++counters_.stereo_flat;
      else if (s == Status::kRejected) ++counters_.stereo_rejected;
      else ++counters_.stereo_out_of_range;
      continue;
    }
    // Left-right check: back from the integer right column; expected at ui + (rR - uR).
    const int rr = static_cast<int>(std::lround(fw.u_px));
    if (!ok(match_along_row(gr, gl, rr, vi, d_min_, d_max_, -1, cfg_.match, &bw)) ||
        std::fabs(bw.u_px - (static_cast<float>(ui) + (static_cast<float>(rr) - fw.u_px))) >
            static_cast<float>(cfg_.lr_tolerance_px)) {
      ++counters_.lr_failed;
      continue;
    }
    stL_[m] = detL_[i];
    stR_[m] = cv::Point2f(fw.u_px + (u - static_cast<float>(ui)), v);
    ++m;
  }
  for (std::uint32_t i = 0; i < m; ++i) tmp_[i] = stR_[i];
  refine(right, tmp_.data(), m);
  std::uint32_t k = 0;
  const float max_shift = static_cast<float>(cfg_.subpix_max_shift_px);
  for (std::uint32_t i = 0; i < m; ++i) {
    const float du = tmp_[i].x - stR_[i].x, dv = tmp_[i].y - stR_[i].y;
    const float disp = stL_[i].x - tmp_[i].x;
    if (du * du + dv * dv > max_shift * max_shift || !(disp > 0.5f)) {
      ++counters_.subpix_moved;
      continue;
    }
    stL_[k] = stL_[i];
    stR_[k] = cv::Point2f(tmp_[i].x, stL_[i].y);  // rectified: the right point on the left row
    ++k;
  }
  return k;
}

// Temporal matches: the previous stereo features tracked into this frame, left in left and right
// in right, by pyramidal KLT (cv::calcOpticalFlowPyrLK on the stored pyramids, initial flow =
// the change of window origin), tracked back, kept when the round trip returns within
// fb_tolerance_px, and kept when the left and right tracks stay on one row
// with positive disparity. Writes the sensor-pixel rows out_[0..3]; returns their number.
std::uint32_t FrontEnd::link_previous(double ou, double ov) {
  const std::uint32_t n = n_prev_;
  if (n == 0) return 0;
  const float su = static_cast<float>(prev_ou_ - ou), sv = static_cast<float>(prev_ov_ - ov);
  const cv::Size win(cfg_.klt_window_px, cfg_.klt_window_px);
  const cv::TermCriteria crit(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, cfg_.klt_iterations,
                              cfg_.klt_epsilon_px);
  Pts* prev[2] = {&prevL_, &prevR_};
  for (int s = 0; s < 2; ++s) {
    for (std::uint32_t i = 0; i < n; ++i) {
      fwd_[s][i] = (*prev[s])[i] + cv::Point2f(su, sv);
      bwd_[s][i] = (*prev[s])[i];
    }
    cv::Mat p0 = points_header(prev[s]->data(), n), p1 = points_header(fwd_[s].data(), n);
    cv::Mat pb = points_header(bwd_[s].data(), n);
    cv::Mat stf(static_cast<int>(n), 1, CV_8UC1, st_fwd_[s].data()), stb(static_cast<int>(n), 1, CV_8UC1, st_bwd_[s].data());
    cv::Mat err(static_cast<int>(n), 1, CV_32FC1, err_[s].data());
    cv::calcOpticalFlowPyrLK(pyr_prev_[s], pyr_cur_[s], p0, p1, stf, err, win, cfg_.klt_levels, crit,
                             cv::OPTFLOW_USE_INITIAL_FLOW);
    cv::calcOpticalFlowPyrLK(pyr_cur_[s], pyr_prev_[s], p1, pb, stb, err, win, cfg_.klt_levels, crit,
                             cv::OPTFLOW_USE_INITIAL_FLOW);
  }
  // Keep the rows whose four tracks converged and returned. (No cornerSubPix on the tracks: KLT
  // follows the refined corner of frame t without bias, a re-refinement would re-anchor it.)
  const float fb2 = static_cast<float>(cfg_.fb_tolerance_px * cfg_.fb_tolerance_px);
  std::uint32_t k = 0;
  for (std::uint32_t i = 0; i < n; ++i) {
    if (!st_fwd_[0][i] || !st_fwd_[1][i] || !st_bwd_[0][i] || !st_bwd_[1][i]) {
      ++counters_.klt_lost;
      continue;
    }
    bool fb_ok = true;
    for (int s = 0; s < 2; ++s) {
      const cv::Point2f d = bwd_[s][i] - (*prev[s])[i];
      fb_ok = fb_ok && (d.x * d.x + d.y * d.y <= fb2);
    }
    if (!fb_ok) {
      ++counters_.fb_failed;
      continue;
    }
    prevL_[k] = prevL_[i];
    prevR_[k] = prevR_[i];
    fwd_[0][k] = fwd_[0][i];
    fwd_[1][k] = fwd_[1][i];
    ++k;
  }
  // Rectified-geometry checks and the output rows (sensor pixels; right v = left v).
  std::uint32_t m = 0;
  const float row_tol = static_cast<float>(cfg_.row_tolerance_px);
  for (std::uint32_t i = 0; i < k; ++i) {
    if (std::fabs(fwd_[0][i].y - fwd_[1][i].y) > row_tol || !(fwd_[0][i].x - fwd_[1][i].x > 0.5f)) {
      ++counters_.row_failed;
      continue;
    }
    out_[0][m] = Vec2<double>(prevL_[i].x + prev_ou_, prevL_[i].y + prev_ov_);
    out_[1][m] = Vec2<double>(prevR_[i].x + prev_ou_, prevL_[i].y + prev_ov_);
    out_[2][m] = Vec2<double>(fwd_[0][i].x + ou, fwd_[0][i].y + ov);
    out_[3][m] = Vec2<double>(fwd_[1][i].x + ou, fwd_[0][i].y + ov);
    ++m;
  }
  return m;
}

}  // namespace vision
}  // namespace stereonav
