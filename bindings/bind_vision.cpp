// Bindings of flight/include/stereonav/vision: the image front-end (FrontEnd, FrontEndConfig).
#include <memory>
#include <string>

#include "common.hpp"
#include "stereonav/vision/front_end.hpp"

namespace stereonav {
namespace py_bind {

namespace {

using vision::FrameResult;
using vision::FrontEnd;
using vision::FrontEndConfig;
using Img = py::array_t<std::uint8_t, py::array::c_style>;

/// Python view of one processed frame (numpy arrays sized to its counts).
struct PyFrame {
  Status status = Status::kNotInitialised;
  std::uint32_t count = 0, num_detected = 0, num_stereo = 0, num_tracked = 0;
  bool linked = false;
  py::tuple roi;
  py::array_t<double> uvL_t, uvR_t, uvL_t1, uvR_t1, features_left, features_right;
  py::dict counters;
};

py::array_t<double> rows(const Vec2<double>* p, std::uint32_t n) {
  py::array_t<double> a({static_cast<py::ssize_t>(n), static_cast<py::ssize_t>(2)});
  auto w = a.mutable_unchecked<2>();
  for (std::uint32_t i = 0; i < n; ++i) {
    w(i, 0) = p[i].x();
    w(i, 1) = p[i].y();
  }
  return a;
}

Img as_image(const py::handle& obj, const char* name) {
  py::array a = py::array::ensure(obj);
  if (!a) throw py::type_error(std::string(name) + " must be a numpy array");
  if (!a.dtype().is(py::dtype::of<std::uint8_t>()))
    throw py::type_error(std::string(name) + " must be a uint8 image, got dtype " + std::string(py::str(a.dtype())));
  if (a.ndim() != 2) throw py::value_error(std::string(name) + " must be a 2-D (h, w) grey image");
  return Img::ensure(a);
}

}  // namespace

void bind_vision(py::module_& m) {
  py::class_<FrontEndConfig>(m, "FrontEndConfig",
                             "Settings of the image front-end (docs/frontend.md); every field has a working default.\n"
                             "FrontEndConfig(max_features=200, min_range_m=15.0, ...) sets fields by keyword.")
      .def(py::init([](const py::kwargs& kw) {
        FrontEndConfig c;
        py::object o = py::cast(&c, py::return_value_policy::reference);
        for (auto item : kw) {
          const std::string k = py::str(item.first);
          if (!py::hasattr(o, k.c_str()) || k.rfind("__", 0) == 0)
            throw py::type_error("FrontEndConfig has no field '" + k + "'");
          py::setattr(o, k.c_str(), item.second);
        }
        return c;
      }))
      .def_readwrite("max_features", &FrontEndConfig::max_features, "features per frame (<= kMaxFeatures)")
      .def_readwrite("min_features", &FrontEndConfig::min_features, "fewer stereo features: TOO_FEW_POINTS")
      .def_readwrite("quality_level", &FrontEndConfig::quality_level, "corner strength relative to the best")
      .def_readwrite("min_distance_px", &FrontEndConfig::min_distance_px, "[px] corner spacing")
      .def_readwrite("block_size_px", &FrontEndConfig::block_size_px, "[px] structure-tensor window (odd)")
      .def_readwrite("subpix_half_px", &FrontEndConfig::subpix_half_px, "[px] cornerSubPix half window")
      .def_readwrite("auto_roi", &FrontEndConfig::auto_roi, "ROI = bounding box of the bright target")
      .def_readwrite("roi_threshold_dn", &FrontEndConfig::roi_threshold_dn, "[DN]")
      .def_readwrite("roi_margin_px", &FrontEndConfig::roi_margin_px, "[px]")
      .def_readwrite("min_range_m", &FrontEndConfig::min_range_m, "[m] -> largest disparity searched")
      .def_readwrite("max_range_m", &FrontEndConfig::max_range_m, "[m] -> smallest disparity searched")
      .def_readwrite("disparity_margin_px", &FrontEndConfig::disparity_margin_px, "[px]")
      .def_property("patch_half_px", [](const FrontEndConfig& c) { return c.match.patch_half_px; },
                    [](FrontEndConfig& c, int v) { c.match.patch_half_px = v; }, "[px] NCC patch half size")
      .def_property("ncc_min", [](const FrontEndConfig& c) { return c.match.ncc_min; },
                    [](FrontEndConfig& c, float v) { c.match.ncc_min = v; }, "minimum NCC of a stereo match")
      .def_property("uniqueness", [](const FrontEndConfig& c) { return c.match.uniqueness; },
                    [](FrontEndConfig& c, float v) { c.match.uniqueness = v; },
                    "accept if (1 - best) <= uniqueness * (1 - second best)")
      .def_property("min_texture_dn", [](const FrontEndConfig& c) { return c.match.min_texture_dn; },
                    [](FrontEndConfig& c, float v) { c.match.min_texture_dn = v; }, "[DN] flat-patch floor")
      .def_readwrite("lr_tolerance_px", &FrontEndConfig::lr_tolerance_px, "[px] left-right check")
      .def_readwrite("subpix_max_shift_px", &FrontEndConfig::subpix_max_shift_px, "[px]")
      .def_readwrite("klt_window_px", &FrontEndConfig::klt_window_px, "[px] odd")
      .def_readwrite("klt_levels", &FrontEndConfig::klt_levels, "pyramid levels above 0")
      .def_readwrite("klt_iterations", &FrontEndConfig::klt_iterations, "per level")
      .def_readwrite("klt_epsilon_px", &FrontEndConfig::klt_epsilon_px, "[px]")
      .def_readwrite("fb_tolerance_px", &FrontEndConfig::fb_tolerance_px, "[px] forward-backward check")
      .def_readwrite("row_tolerance_px", &FrontEndConfig::row_tolerance_px, "[px] tracked left/right same row")
      .def_readwrite("image_width_px", &FrontEndConfig::image_width_px, "[px] preallocation (0: first frame)")
      .def_readwrite("image_height_px", &FrontEndConfig::image_height_px, "[px]");

  py::class_<PyFrame>(m, "FrontEndResult", "One processed stereo frame: status, counts and the correspondences.")
      .def_readonly("status", &PyFrame::status)
      .def_readonly("count", &PyFrame::count, "correspondences linking the previous frame to this one")
      .def_readonly("num_detected", &PyFrame::num_detected, "corners detected in the left ROI")
      .def_readonly("num_stereo", &PyFrame::num_stereo, "corners stereo-matched in this frame")
      .def_readonly("num_tracked", &PyFrame::num_tracked, "previous features tracked into this frame")
      .def_readonly("linked", &PyFrame::linked, "a previous frame with features existed")
      .def_readonly("roi", &PyFrame::roi, "(u0, v0, w, h) detection ROI in image pixels")
      .def_readonly("uvL_t", &PyFrame::uvL_t, "(count, 2) [px] sensor pixels, previous frame, left")
      .def_readonly("uvR_t", &PyFrame::uvR_t, "(count, 2) previous frame, right")
      .def_readonly("uvL_t1", &PyFrame::uvL_t1, "(count, 2) this frame, left")
      .def_readonly("uvR_t1", &PyFrame::uvR_t1, "(count, 2) this frame, right")
      .def_readonly("features_left", &PyFrame::features_left, "(num_stereo, 2) this frame's stereo features, left")
      .def_readonly("features_right", &PyFrame::features_right, "(num_stereo, 2) their right matches")
      .def_readonly("counters", &PyFrame::counters, "rejections by stage")
      .def("__repr__", [](const PyFrame& f) {
        return "FrontEndResult(status=" + std::string(to_string(f.status)) + ", count=" + std::to_string(f.count) +
               ", num_detected=" + std::to_string(f.num_detected) + ", num_stereo=" + std::to_string(f.num_stereo) +
               ")";
      });

  py::class_<FrontEnd, std::unique_ptr<FrontEnd>>(
      m, "FrontEnd",
      "The flight image front-end (flight/vision, OpenCV): corners in the left ROI, stereo matches along the\n"
      "row, KLT temporal matches from the previous frame. process(left, right) returns a FrontEndResult whose\n"
      "(uvL_t, uvR_t, uvL_t1, uvR_t1) go straight into MotionEstimator.estimate (empty on the first frame).")
      .def(py::init([](const StereoCamera<double>& cam, const FrontEndConfig& cfg) {
             auto fe = std::make_unique<FrontEnd>();
             throw_if_failed(fe->configure(cam, cfg), "FrontEnd: bad camera or FrontEndConfig");
             return fe;
           }),
           py::arg("camera"), py::arg("config") = FrontEndConfig())
      .def(
          "process",
          [](FrontEnd& fe, const py::object& left, const py::object& right, std::pair<double, double> origin) {
            const Img L = as_image(left, "left"), R = as_image(right, "right");
            const vision::GrayView gl{L.data(), static_cast<int>(L.shape(1)), static_cast<int>(L.shape(0)),
                                      static_cast<int>(L.strides(0))};
            const vision::GrayView gr{R.data(), static_cast<int>(R.shape(1)), static_cast<int>(R.shape(0)),
                                      static_cast<int>(R.strides(0))};
            FrameResult r;
            {
              py::gil_scoped_release nogil;
              r = fe.process(gl, gr, origin.first, origin.second);
            }
            PyFrame f;
            f.status = r.status;
            f.count = r.count;
            f.num_detected = r.num_detected;
            f.num_stereo = r.num_stereo;
            f.num_tracked = r.num_tracked;
            f.linked = r.linked;
            f.roi = py::make_tuple(r.roi.u0, r.roi.v0, r.roi.w, r.roi.h);
            f.uvL_t = rows(fe.uvL_t(), r.count);
            f.uvR_t = rows(fe.uvR_t(), r.count);
            f.uvL_t1 = rows(fe.uvL_t1(), r.count);
            f.uvR_t1 = rows(fe.uvR_t1(), r.count);
            const std::uint32_t nf = ok(r.status) ? fe.num_features() : 0u;
            f.features_left = rows(fe.features_left(), nf);
            f.features_right = rows(fe.features_right(), nf);
            const auto& c = fe.counters();
            f.counters["stereo_out_of_range"] = c.stereo_out_of_range;
            f.counters["stereo_flat"] = c.stereo_flat;
            f.counters["stereo_rejected"] = c.stereo_rejected;
            f.counters["lr_failed"] = c.lr_failed;
            f.counters["subpix_moved"] = c.subpix_moved;
            f.counters["klt_lost"] = c.klt_lost;
            f.counters["fb_failed"] = c.fb_failed;
            f.counters["row_failed"] = c.row_failed;
            return f;
          },
          py::arg("left"), py::arg("right"), py::arg("origin") = std::pair<double, double>(0.0, 0.0),
          "Process one rectified stereo pair: left, right uint8 (h, w) images of the same size; origin (u0, v0)\n"
          "[px]: the sensor pixel of image pixel (0, 0) when the images are a window of a larger sensor.\n"
          "Degenerate frames return status TOO_FEW_POINTS and no correspondences.")
      .def("reset", &FrontEnd::reset, "Forget the previous frame.")
      .def_property_readonly("disparity_window",
                             [](const FrontEnd& fe) { return std::make_pair(fe.disparity_min_px(), fe.disparity_max_px()); },
                             "(d_min, d_max) [px] searched along the row")
      .def_property_readonly("config", [](const FrontEnd& fe) { return fe.config(); });
  m.attr("MAX_FEATURES") = cap::kMaxFeatures;
}

}  // namespace py_bind
}  // namespace stereonav
