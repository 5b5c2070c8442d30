// The image front-end (paper 000, step 1: reference points on the target found with OpenCV):
// features in the left image inside a region of interest around the target, stereo matches
// along the epipolar row, and temporal matches from the previous stereo frame by pyramidal
// Lucas-Kanade with a forward-backward check. Output: the rows (uvL_t, uvR_t, uvL_t1, uvR_t1)
// that MotionEstimator::estimate takes. docs/frontend.md describes the method, the bounds and the
// heap allocations OpenCV makes per call.
//
// Bounds: at most cap::kMaxFeatures features per frame; every per-feature buffer is a fixed-size
// member; the image pyramids are allocated by configure() (when the image size is given) or on
// the first frame of a size, then reused. Entry points return a Status and never throw (OpenCV
// is built with exceptions; cv::Exception and std::exception are caught at the boundary).
#pragma once

#include <array>
#include <cstdint>
#include <vector>

#include <opencv2/core.hpp>

#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/geometry/stereo_camera.hpp"
#include "stereonav/vision/stereo_match.hpp"

namespace stereonav {
namespace vision {

/// Region of interest in image pixels: columns [u0, u0 + w), rows [v0, v0 + h).
struct Roi {
  int u0 = 0, v0 = 0, w = 0, h = 0;  //!< [px]
};

/// Front-end settings; every field has a working default (the debris-approach camera).
struct FrontEndConfig {
  // Detection: Shi-Tomasi minimum-eigenvalue corners (docs/frontend.md: why not FAST or ORB).
  std::uint32_t max_features = 200;    //!< per frame, <= cap::kMaxFeatures
  std::uint32_t min_features = 8;      //!< fewer stereo-matched features: kTooFewPoints
  double quality_level = 0.05;         //!< [-] corners weaker than this fraction of the best are dropped
  double min_distance_px = 4.0;        //!< [px] minimum spacing of accepted corners
  int block_size_px = 5;               //!< [px] structure-tensor window (odd, 3..11)
  int subpix_half_px = 3;              //!< [px] cornerSubPix half window (1..5)
  // Region of interest: bounding box of the pixels brighter than roi_threshold_dn (the target
  // against dark space), grown by roi_margin_px. auto_roi = false: the whole image.
  bool auto_roi = true;
  int roi_threshold_dn = 12;           //!< [DN]
  int roi_margin_px = 8;               //!< [px]
  // Stereo: disparity window from the range interval, d = f B / range (paper 000 eq 8).
  double min_range_m = 10.0;           //!< [m] nearest expected target range -> largest disparity
  double max_range_m = 150.0;          //!< [m] farthest -> smallest disparity
  int disparity_margin_px = 2;         //!< [px] added on both sides of the window
  RowMatchConfig match{};              //!< NCC patch, thresholds, uniqueness
  double lr_tolerance_px = 1.0;        //!< [px] left-right check: back-match within this of the start
  double subpix_max_shift_px = 1.0;    //!< [px] cornerSubPix may move a matched point at most this
  // Temporal: pyramidal KLT.
  int klt_window_px = 11;              //!< [px] odd, 5..31
  int klt_levels = 3;                  //!< pyramid levels above level 0, <= kMaxPyramidLevels - 1
  int klt_iterations = 20;             //!< per level
  double klt_epsilon_px = 0.01;        //!< [px]
  double fb_tolerance_px = 0.5;        //!< [px] forward-backward round trip must return within this
  double row_tolerance_px = 1.5;       //!< [px] tracked left and right points stay on one row
  // Preallocation: image size of the sequence (0 = taken from the first frame).
  int image_width_px = 0;              //!< [px]
  int image_height_px = 0;             //!< [px]
};

/// Per-frame outcome. Correspondences (count rows) are read with FrontEnd::uvL_t() etc.
struct FrameResult {
  Status status = Status::kNotInitialised;
  std::uint32_t count = 0;          //!< correspondences linking the previous frame to this one
  std::uint32_t num_detected = 0;   //!< corners detected in the left ROI of this frame
  std::uint32_t num_stereo = 0;     //!< of which stereo-matched (left-right checked)
  std::uint32_t num_tracked = 0;    //!< previous stereo features whose left and right tracks survived
  bool linked = false;              //!< a previous frame with features existed
  Roi roi{};                        //!< the left image ROI used for detection
};

/// Counters of the rejections of one frame (diagnostics, telemetry).
struct FrameCounters {
  std::uint32_t stereo_out_of_range = 0, stereo_flat = 0, stereo_rejected = 0, lr_failed = 0,
                subpix_moved = 0, klt_lost = 0, fb_failed = 0, row_failed = 0;
};

class FrontEnd {
 public:
  FrontEnd();

  /// Validate and store the camera and settings; preallocate the pyramids when the image size is
  /// set. kInvalidArgument / camera status on bad input (the front-end stays unconfigured).
  Status configure(const StereoCamera<double>& camera, const FrontEndConfig& config);

  /// Process one rectified stereo pair (8-bit, same size). `origin_u/v_px`: sensor coordinates
  /// of image pixel (0, 0) (a window of a larger sensor); all output pixels are sensor pixels.
  /// The first frame (or the first after a failed one) returns kOk with linked = false and no
  /// correspondences. Degenerate frames (blank, saturated, target out of view, too few
  /// features) return kTooFewPoints and no correspondences; bad images kInvalidArgument or
  /// kCapacityExceeded. Never throws.
  FrameResult process(const GrayView& left, const GrayView& right, double origin_u_px = 0.0,
                      double origin_v_px = 0.0);

  /// Forget the previous frame (the next one starts a new track).
  void reset();

  bool configured() const { return configured_; }
  const FrontEndConfig& config() const { return cfg_; }
  const FrameCounters& counters() const { return counters_; }
  /// Disparity window [px] in use.
  int disparity_min_px() const { return d_min_; }
  int disparity_max_px() const { return d_max_; }

  /// Rows 0..count-1 of the last frame's correspondences (sensor pixels).
  const Vec2<double>* uvL_t() const { return out_[0].data(); }
  const Vec2<double>* uvR_t() const { return out_[1].data(); }
  const Vec2<double>* uvL_t1() const { return out_[2].data(); }
  const Vec2<double>* uvR_t1() const { return out_[3].data(); }
  /// The last frame's stereo features (num_stereo rows, sensor pixels), the t side of the next link.
  std::uint32_t num_features() const { return n_cur_; }
  const Vec2<double>* features_left() const { return featL_.data(); }
  const Vec2<double>* features_right() const { return featR_.data(); }

 private:
  using Pts = std::array<cv::Point2f, cap::kMaxFeatures>;
  FrameResult process_unchecked(const GrayView& left, const GrayView& right, double ou, double ov);
  Status prepare_pyramids(const cv::Mat& left, const cv::Mat& right);
  Roi find_roi(const cv::Mat& img) const;
  std::uint32_t detect(const cv::Mat& img, const Roi& roi);
  std::uint32_t stereo_match(const cv::Mat& left, const cv::Mat& right, std::uint32_t n);
  std::uint32_t link_previous(double ou, double ov);
  void refine(const cv::Mat& img, cv::Point2f* pts, std::uint32_t n);

  StereoCamera<double> cam_{};
  FrontEndConfig cfg_{};
  bool configured_ = false;
  int d_min_ = 1, d_max_ = 2;
  FrameCounters counters_{};

  // Image pyramids (with derivatives) of the previous and the current frame, left and right.
  std::vector<cv::Mat> pyr_prev_[2], pyr_cur_[2];
  cv::Mat eig_;              // min-eigenvalue image, kMaxImage size, reused through ROI headers
  cv::Size size_{0, 0};      // image size of the stored pyramids
  bool have_prev_ = false;
  double prev_ou_ = 0.0, prev_ov_ = 0.0;

  // Candidate corners (value, index) for the bounded top-K selection.
  struct Candidate {
    float score;
    int u, v;
  };
  std::array<Candidate, cap::kMaxCornerCandidates> cand_{};

  // Per-feature buffers (image pixels of the current images unless said otherwise).
  Pts detL_{}, stL_{}, stR_{}, tmp_{};            // detections; stereo pairs left/right
  Pts prevL_{}, prevR_{};                          // previous frame's stereo features (its image px)
  Pts fwd_[2]{}, bwd_[2]{};                        // forward and backward KLT tracks
  std::array<std::uint8_t, cap::kMaxFeatures> st_fwd_[2]{}, st_bwd_[2]{};
  std::array<float, cap::kMaxFeatures> err_[2]{};
  std::uint32_t n_prev_ = 0, n_cur_ = 0;
  std::array<Vec2<double>, cap::kMaxFeatures> out_[4];
  std::array<Vec2<double>, cap::kMaxFeatures> featL_{}, featR_{};
};

}  // namespace vision
}  // namespace stereonav
