// Front-end tests on synthetic images with a known stereo shift and a known motion, and on
// degenerate images (each must give a status and zero correspondences, never a crash).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

#include <opencv2/imgproc.hpp>

#include "stereonav/vision/front_end.hpp"

using namespace stereonav;
using namespace stereonav::vision;

namespace {

constexpr int kW = 320, kH = 240;

StereoCamera<double> camera() {
  StereoCamera<double> c;
  c.focal_px = 1000.0;
  c.cx_px = 160.0;
  c.cy_px = 120.0;
  c.baseline_m = 0.3;  // f B = 300 px m
  return c;
}

FrontEndConfig config() {
  FrontEndConfig c;
  c.min_range_m = 10.0;   // d <= 30 px
  c.max_range_m = 100.0;  // d >= 3 px
  return c;
}

/// A random-block texture (8 px cells, 40/220 DN) blurred by 1.5 px, on a black background
/// outside the rectangle [40, 280) x [30, 210).
cv::Mat texture(unsigned seed) {
  cv::RNG rng(seed);
  cv::Mat cells(30, 40, CV_8UC1);
  for (int v = 0; v < cells.rows; ++v)
    for (int u = 0; u < cells.cols; ++u) cells.at<std::uint8_t>(v, u) = rng.uniform(0, 2) ? 220 : 40;
  cv::Mat big;
  cv::resize(cells, big, cv::Size(kW, kH), 0, 0, cv::INTER_NEAREST);
  cv::Mat img = cv::Mat::zeros(kH, kW, CV_8UC1);
  big(cv::Rect(40, 30, 240, 180)).copyTo(img(cv::Rect(40, 30, 240, 180)));
  cv::Mat out;
  cv::GaussianBlur(img, out, cv::Size(0, 0), 1.5);
  return out;
}

/// dst(x, y) = src(x + a, y + b) (bilinear): a feature of src at u appears in dst at u - a.
cv::Mat shifted(const cv::Mat& src, double a, double b) {
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, a, 0, 1, b);
  cv::Mat dst;
  cv::warpAffine(src, dst, M, src.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  return dst;
}

GrayView view(const cv::Mat& m) { return GrayView{m.ptr<std::uint8_t>(0), m.cols, m.rows, static_cast<int>(m.step[0])}; }

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 1e9 : v[v.size() / 2];
}

}  // namespace

TEST(FrontEnd, KnownStereoShiftAndMotionRecoveredToSubPixel) {
  FrontEnd fe;
  ASSERT_EQ(fe.configure(camera(), config()), Status::kOk);
  const double d = 12.3, a = 2.6, b = -1.4;  // disparity; motion of the scene between frames [px]
  const cv::Mat L0 = texture(7);
  const cv::Mat R0 = shifted(L0, d, 0.0);
  const cv::Mat L1 = shifted(L0, -a, -b);  // features move by (+a, +b)
  const cv::Mat R1 = shifted(L1, d, 0.0);
  const FrameResult r0 = fe.process(view(L0), view(R0), 100.0, 50.0);  // a window at (100, 50)
  EXPECT_EQ(r0.status, Status::kOk);
  EXPECT_FALSE(r0.linked);
  EXPECT_EQ(r0.count, 0u);
  ASSERT_GE(r0.num_stereo, 40u);
  std::vector<double> ed;
  for (std::uint32_t i = 0; i < fe.num_features(); ++i)
    ed.push_back(std::fabs(fe.features_left()[i].x() - fe.features_right()[i].x() - d));
  for (std::uint32_t i = 0; i < fe.num_features(); ++i) {  // sensor pixels: inside the window
    EXPECT_GE(fe.features_left()[i].x(), 100.0 + 39.0);
    EXPECT_GE(fe.features_left()[i].y(), 50.0 + 29.0);
  }
  EXPECT_LT(median(ed), 0.05);
  EXPECT_LT(*std::max_element(ed.begin(), ed.end()), 0.5);

  // The next window starts 3 px further right and 2 px further down: the scene moves by
  // (a - 3, b - 2) in image pixels and by (a, b) in sensor pixels.
  const cv::Mat L1w = shifted(L1, 3.0, 2.0), R1w = shifted(R1, 3.0, 2.0);
  const FrameResult r1 = fe.process(view(L1w), view(R1w), 103.0, 52.0);
  ASSERT_EQ(r1.status, Status::kOk);
  EXPECT_TRUE(r1.linked);
  ASSERT_GE(r1.count, 30u);
  std::vector<double> et, es;
  for (std::uint32_t i = 0; i < r1.count; ++i) {
    et.push_back((fe.uvL_t1()[i] - fe.uvL_t()[i] - Vec2<double>(a, b)).norm());
    et.push_back((fe.uvR_t1()[i] - fe.uvR_t()[i] - Vec2<double>(a, b)).norm());
    es.push_back(std::fabs(fe.uvL_t()[i].x() - fe.uvR_t()[i].x() - d));
    EXPECT_DOUBLE_EQ(fe.uvL_t1()[i].y(), fe.uvR_t1()[i].y());

  }
  EXPECT_LT(median(et), 0.05);
  EXPECT_LT(*std::max_element(et.begin(), et.end()), 0.5);
  EXPECT_LT(median(es), 0.05);
}

TEST(FrontEnd, DegenerateImagesGiveStatusAndNoCorrespondences) {
  FrontEnd fe;
  ASSERT_EQ(fe.configure(camera(), config()), Status::kOk);
  const cv::Mat L = texture(3), R = shifted(L, 12.0, 0.0);
  const cv::Mat blank = cv::Mat::zeros(kH, kW, CV_8UC1);
  const cv::Mat saturated(kH, kW, CV_8UC1, cv::Scalar(255));
  cv::Mat dark_noise(kH, kW, CV_8UC1);  // the target out of view: read noise only
  cv::RNG rng(5);
  rng.fill(dark_noise, cv::RNG::NORMAL, 3.0, 2.0);
  cv::Mat sparse = cv::Mat::zeros(kH, kW, CV_8UC1);  // two squares: 8 corners < min_features
  cv::rectangle(sparse, cv::Rect(60, 60, 30, 30), cv::Scalar(200), cv::FILLED);
  cv::rectangle(sparse, cv::Rect(180, 120, 30, 30), cv::Scalar(200), cv::FILLED);
  cv::GaussianBlur(sparse, sparse, cv::Size(0, 0), 1.0);
  FrontEndConfig c = config();
  c.min_features = 12;
  ASSERT_EQ(fe.configure(camera(), c), Status::kOk);
  const cv::Mat* bad[4] = {&blank, &saturated, &dark_noise, &sparse};
  for (const cv::Mat* img : bad) {
    ASSERT_EQ(fe.process(view(L), view(R)).status, Status::kOk);  // a good frame first
    const FrameResult r = fe.process(view(*img), view(*img));
    EXPECT_EQ(r.status, Status::kTooFewPoints);
    EXPECT_EQ(r.count, 0u);
    EXPECT_EQ(fe.num_features(), 0u);
    const FrameResult again = fe.process(view(L), view(R));  // recovers: a new track starts
    EXPECT_EQ(again.status, Status::kOk);
    EXPECT_FALSE(again.linked);
    EXPECT_EQ(again.count, 0u);
  }
}

TEST(FrontEnd, BadInputsReturnStatus) {
  FrontEnd fe;
  const cv::Mat L = texture(1);
  EXPECT_EQ(fe.process(view(L), view(L)).status, Status::kNotInitialised);
  FrontEndConfig c = config();
  c.max_features = static_cast<std::uint32_t>(cap::kMaxFeatures) + 1;
  EXPECT_EQ(fe.configure(camera(), c), Status::kCapacityExceeded);
  c = config();
  c.block_size_px = 4;
  EXPECT_EQ(fe.configure(camera(), c), Status::kInvalidArgument);
  c = config();
  c.min_range_m = 0.01;  // disparity window beyond cap::kMaxDisparitySearchPx
  EXPECT_EQ(fe.configure(camera(), c), Status::kOutOfRange);
  StereoCamera<double> cam = camera();
  cam.baseline_m = -1.0;
  EXPECT_NE(fe.configure(cam, config()), Status::kOk);
  ASSERT_EQ(fe.configure(camera(), config()), Status::kOk);
  const cv::Mat small(16, 16, CV_8UC1, cv::Scalar(0));
  const cv::Mat other(kH, kW + 2, CV_8UC1, cv::Scalar(0));
  EXPECT_EQ(fe.process(view(small), view(small)).status, Status::kInvalidArgument);
  EXPECT_EQ(fe.process(view(L), view(other)).status, Status::kInvalidArgument);
  EXPECT_EQ(fe.process(GrayView{}, view(L)).status, Status::kInvalidArgument);
  EXPECT_EQ(fe.process(view(L), view(L), std::nan(""), 0.0).status, Status::kNonFinite);
  const cv::Mat huge(8, static_cast<int>(cap::kMaxImageWidthPx) + 1, CV_8UC1, cv::Scalar(0));
  GrayView hv = view(huge);
  hv.height = 40;  // the size check comes before any pixel is read
  EXPECT_EQ(fe.process(hv, hv).status, Status::kCapacityExceeded);
}

TEST(StereoMatch, RowSearchFindsShiftAndRejectsFlatPatches) {
  const cv::Mat L = texture(11), R = shifted(L, 7.25, 0.0);
  RowMatchConfig mc;
  RowMatch m;
  ASSERT_EQ(match_along_row(view(L), view(R), 150, 100, 2, 30, +1, mc, &m), Status::kOk);
  EXPECT_NEAR(m.u_px, 150.0 - 7.25, 0.2);
  EXPECT_GT(m.ncc, 0.95f);
  const cv::Mat flat(kH, kW, CV_8UC1, cv::Scalar(90));
  EXPECT_EQ(match_along_row(view(flat), view(flat), 150, 100, 2, 30, +1, mc, &m), Status::kDegenerate);
  EXPECT_EQ(match_along_row(view(L), view(R), 2, 100, 2, 30, +1, mc, &m), Status::kOutOfRange);
  EXPECT_EQ(match_along_row(view(L), view(R), 150, 100, 30, 2, +1, mc, &m), Status::kInvalidArgument);
}
