// Heap allocations of the image front-end, counted at run time (docs/frontend.md, "Bounds"):
// malloc, calloc, realloc, posix_memalign, aligned_alloc, memalign and operator new are
// interposed with counting versions. The front-end's own buffers are fixed-size members, and
// its pyramids are allocated by configure(); what remains per process() call is what OpenCV
// allocates inside its functions. This test prints the count per call of each OpenCV function
// the front-end uses and of the whole process() call, and fails unless the steady-state count
// is bounded (the same small number on every frame of a 40-frame sequence, none growing).
#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <new>

#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

#include "stereonav/vision/front_end.hpp"
#include "support/alloc_hooks.hpp"  // the counting malloc/new interposers

using namespace stereonav;
using namespace stereonav::vision;

namespace {

constexpr int kW = 512, kH = 384;

cv::Mat texture() {
  cv::RNG rng(7);
  cv::Mat cells(48, 64, CV_8UC1);
  for (int v = 0; v < cells.rows; ++v)
    for (int u = 0; u < cells.cols; ++u) cells.at<std::uint8_t>(v, u) = rng.uniform(0, 2) ? 220 : 40;
  cv::Mat big, out;
  cv::resize(cells, big, cv::Size(kW, kH), 0, 0, cv::INTER_NEAREST);
  cv::Mat img = cv::Mat::zeros(kH, kW, CV_8UC1);
  big(cv::Rect(60, 40, 392, 304)).copyTo(img(cv::Rect(60, 40, 392, 304)));
  cv::GaussianBlur(img, out, cv::Size(0, 0), 1.5);
  return out;
}

cv::Mat shifted(const cv::Mat& src, double a, double b) {
  const cv::Mat M = (cv::Mat_<double>(2, 3) << 1, 0, a, 0, 1, b);
  cv::Mat dst;
  cv::warpAffine(src, dst, M, src.size(), cv::INTER_LINEAR | cv::WARP_INVERSE_MAP, cv::BORDER_CONSTANT, 0);
  return dst;
}

GrayView view(const cv::Mat& m) { return GrayView{m.ptr<std::uint8_t>(0), m.cols, m.rows, static_cast<int>(m.step[0])}; }

template <typename F>
long count(F&& f) {
  const long a = alloc_hooks::allocs.load();
  f();
  return alloc_hooks::allocs.load() - a;
}

}  // namespace

int main() {
  alloc_hooks::counting = true;  // count from here on; count() takes differences
  constexpr int kFrames = 40;
  constexpr long kBoundPerFrame = 128;  // documented bound (docs/frontend.md; measured 92)
  StereoCamera<double> cam;
  cam.focal_px = 1000.0;
  cam.cx_px = 256.0;
  cam.cy_px = 192.0;
  cam.baseline_m = 0.3;
  FrontEndConfig cfg;
  cfg.image_width_px = kW;
  cfg.image_height_px = kH;
  cfg.min_range_m = 10.0;
  cfg.max_range_m = 100.0;
  // The sequence is made before counting (test data, not the front-end's).
  const cv::Mat base = texture();
  static cv::Mat L[kFrames], R[kFrames];
  for (int k = 0; k < kFrames; ++k) {
    L[k] = shifted(base, -0.7 * k, 0.3 * k);
    R[k] = shifted(L[k], 12.3, 0.0);
  }
  static FrontEnd fe;  // static storage, like a flight object
  const long n_configure = count([&] { (void)fe.configure(cam, cfg); });
  long per[kFrames];
  std::uint32_t rows = 0;
  for (int k = 0; k < kFrames; ++k) {
    per[k] = count([&] {
      const FrameResult r = fe.process(view(L[k]), view(R[k]));
      rows = r.count;
    });
  }
  long lo = per[2], hi = per[2];
  for (int k = 2; k < kFrames; ++k) {
    lo = per[k] < lo ? per[k] : lo;
    hi = per[k] > hi ? per[k] : hi;
  }
  // The OpenCV calls one by one, on the same data and with preallocated outputs as in process().
  cv::Mat eig(kH, kW, CV_32FC1);
  std::vector<cv::Mat> p0, p1;
  p0.reserve(16);
  p1.reserve(16);
  cv::buildOpticalFlowPyramid(L[0], p0, cv::Size(11, 11), 3, true, cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT, false);
  cv::buildOpticalFlowPyramid(L[1], p1, cv::Size(11, 11), 3, true, cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT, false);
  static cv::Point2f pts[200], nxt[200];
  static std::uint8_t st[200];
  static float err[200];
  for (int i = 0; i < 200; ++i) pts[i] = nxt[i] = cv::Point2f(80.0f + static_cast<float>(i % 20) * 17.0f, 60.0f + static_cast<float>(i / 20) * 25.0f);
  cv::Mat mp(200, 1, CV_32FC2, pts), mn(200, 1, CV_32FC2, nxt), ms(200, 1, CV_8UC1, st), me(200, 1, CV_32FC1, err);
  const cv::Rect roi(40, 30, 420, 320);
  cv::Mat eroi = eig(roi);
  const long n_eig = count([&] { cv::cornerMinEigenVal(L[0](roi), eroi, 5, 3, cv::BORDER_REPLICATE); });
  double mx = 0.0;
  const long n_minmax = count([&] { cv::minMaxLoc(eroi, nullptr, &mx); });
  const long n_subpix = count([&] {
    cv::cornerSubPix(L[0], mp, cv::Size(3, 3), cv::Size(-1, -1),
                     cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 20, 0.01));
  });
  const long n_pyr = count([&] {
    cv::buildOpticalFlowPyramid(L[2], p0, cv::Size(11, 11), 3, true, cv::BORDER_REFLECT_101, cv::BORDER_CONSTANT, false);
  });
  const long n_klt = count([&] {
    cv::calcOpticalFlowPyrLK(p0, p1, mp, mn, ms, me, cv::Size(11, 11), 3,
                             cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 20, 0.01),
                             cv::OPTFLOW_USE_INITIAL_FLOW);
  });
  std::printf("heap allocations (malloc/new/posix_memalign), image %dx%d, %u correspondences per frame:\n", kW, kH, rows);
  std::printf("  FrontEnd::configure (preallocation)  %ld\n", n_configure);
  std::printf("  process(), frame 0 / frame 1         %ld / %ld\n", per[0], per[1]);
  std::printf("  process(), frames 2..%d min / max    %ld / %ld (bound %ld)\n", kFrames - 1, lo, hi, kBoundPerFrame);
  std::printf("  cv::cornerMinEigenVal                %ld\n", n_eig);
  std::printf("  cv::minMaxLoc                        %ld\n", n_minmax);
  std::printf("  cv::cornerSubPix (200 points)        %ld\n", n_subpix);
  std::printf("  cv::buildOpticalFlowPyramid (reuse)  %ld\n", n_pyr);
  std::printf("  cv::calcOpticalFlowPyrLK (200 pts)   %ld\n", n_klt);
  bool ok = rows >= 50 && hi <= kBoundPerFrame && hi - lo <= 2 && per[kFrames - 1] <= per[2] + 2;
  std::printf("%s\n", ok ? "PASS: bounded per-frame allocations" : "FAIL");
  return ok ? 0 : 1;
}
