// The flight pipeline behind stereonav-fsw: telecommands and measurement frames in, telemetry
// out, as CCSDS space packets on a byte stream (docs/packets.md). One object holds every
// component and buffer (construct it once, in static storage on the target); it allocates
// nothing, throws nothing and has no global state. The same object runs inside stereonav-fsw
// (host, aarch64) and inside the Python binding (stereonav.flight.Pipeline), so the HIL driver
// exercises one code path three ways.
//
// Components are member slots selected by the mode telecommand:
//   Mode::kStereoMotion  estimator_ + tracker_ (paper 000)                 implemented
//   Mode::kFilter        RelativeNavFilter (paper 002), flight/filter/     implemented (pipeline_filter.cpp)
//   Mode::kMonoPose      mono_ + the rigid-body prior (paper 001)        implemented (pipeline_mono.cpp)
// Each mode has its own configure and frame telecommands (docs/packets.md). Adding one: members
// here, its APIDs in packet_defs.hpp, cases in dispatch / tc_set_mode / tc_reset, and its frame
// handler built on frame_admissible and end_frame (the checks and the tail every frame shares).
#pragma once

#include <cstddef>
#include <cstdint>

#include "stereonav/app/stage_cycles.hpp"
#include "stereonav/config/capacities.hpp"
#include "stereonav/core/status.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/dynamics/rigid_body.hpp"
#include "stereonav/estimation/motion_estimator.hpp"
#include "stereonav/estimation/motion_tracker.hpp"
#include "stereonav/estimation/mono_pose.hpp"
#include "stereonav/filter/relative_nav_filter.hpp"
#include "stereonav/geometry/stereo_camera.hpp"
#include "stereonav/io/packet_defs.hpp"
#include "stereonav/io/space_packet.hpp"

namespace stereonav {

/// Where telemetry goes: called once per packet with its bytes (sync marker first).
using TmWriter = void (*)(void* ctx, const std::uint8_t* bytes, std::size_t n);

/// The counters of the HOUSEKEEPING packet.
struct PipelineCounters {
  std::uint32_t frames_received = 0;   //!< well-formed FRAME packets
  std::uint32_t frames_ok = 0;         //!< frames whose estimate had status kOk
  std::uint32_t packets_accepted = 0;  //!< well-formed telecommands of a known APID
  std::uint32_t packets_rejected = 0;  //!< refused by the framer or the dispatcher (one event each)
  std::uint32_t bytes_discarded = 0;   //!< garbage bytes outside packets
  std::uint32_t events_emitted = 0;
  std::uint32_t tc_sequence_gaps = 0;  //!< per-APID sequence counts that did not follow on
  std::uint16_t last_tc_seq = io::kNoSeq;
  std::uint16_t last_tc_apid = io::kNoApid;
};

template <typename S>
class Pipeline {
 public:
  Pipeline() = default;
  Pipeline(const Pipeline&) = delete;
  Pipeline& operator=(const Pipeline&) = delete;

  /// Set the telemetry sink and the cycle clock (nullptr: every count is 0). kInvalidArgument
  /// (and nothing changed) for a null writer.
  Status attach(TmWriter writer, void* ctx, CycleClock clock);
  /// Emit the BOOT event (call once, after attach).
  void start();
  /// Feed received bytes (any split of the stream gives the same telemetry). Link and command
  /// errors are reported as EVENT packets, not here; kInvalidArgument only for data == nullptr
  /// with n > 0.
  Status receive(const std::uint8_t* data, std::size_t n);
  /// The stream ended: resolve what is buffered (truncated packet, trailing garbage).
  void end_of_stream();

  io::Mode mode() const { return mode_; }
  bool configured() const { return configured_; }
  const PipelineCounters& counters() const { return counters_; }
  const StageCycles& cycles() const { return cycles_; }
  const TrackerState<S>& tracker_state() const { return tracker_.state(); }
  const EstimateResult<S>& last_result() const { return result_; }
  bool mono_configured() const { return mono_configured_; }
  const MonoPoseResult<S>& last_mono_result() const { return mono_result_; }
  bool filter_configured() const { return filter_configured_; }
  const RelativeNavFilter<S>& filter() const { return filter_; }

 private:
  void drain(bool end_of_stream);
  void on_item(const io::FramerItem& item, std::uint64_t t0);
  void dispatch(const io::PrimaryHeader& h, const std::uint8_t* payload, std::size_t n, std::uint64_t t0);
  void note_sequence(const io::PrimaryHeader& h, std::size_t slot);
  void tc_configure(const io::PrimaryHeader& h, const std::uint8_t* p);
  void tc_reset(const io::PrimaryHeader& h);
  void tc_set_mode(const io::PrimaryHeader& h, const std::uint8_t* p);
  void run_frame(const io::PrimaryHeader& h, const std::uint8_t* p, std::size_t n, std::uint64_t t0);
  void run_stereo_motion(const std::uint8_t* p, std::size_t count, std::uint64_t t0);
  // Mono pose slot (paper 001), pipeline_mono.cpp.
  void tc_mono_configure(const io::PrimaryHeader& h, const std::uint8_t* p);
  void run_mono_frame(const io::PrimaryHeader& h, const std::uint8_t* p, std::size_t n, std::uint64_t t0);
  void reset_mono_chain();
  // Relative-navigation filter slot (paper 002), pipeline_filter.cpp.
  void tc_filter_configure(const io::PrimaryHeader& h, const std::uint8_t* p);
  void run_filter_frame(const io::PrimaryHeader& h, const std::uint8_t* p, std::uint64_t t0);
  void reset_filter();
  /// The FRAME_REJECTED / NOT_CONFIGURED / MODE_MISMATCH checks every frame packet shares: false
  /// (and the event emitted) when the frame of mode `want` cannot run now.
  bool frame_admissible(const io::PrimaryHeader& h, io::Mode want, bool slot_configured, std::uint32_t count);
  void end_frame(bool encoded, std::uint64_t t0, std::uint64_t t1, std::uint64_t t2, std::uint64_t t3);
  void periodic_housekeeping();
  void emit_housekeeping();
  void emit_cycles();
  void emit_event(io::EventCode code, io::Severity sev, Status status, std::uint16_t apid, std::uint16_t seq,
                  std::uint32_t detail);
  /// Encode one TM packet into tx_ (next sequence count of its APID); false if it did not fit.
  bool encode_tm(io::TmApid apid, const std::uint8_t* payload, std::size_t n);
  void write_tx();

  TmWriter writer_ = nullptr;
  void* writer_ctx_ = nullptr;
  StageCycles cycles_;

  // Configuration and mode.
  io::Mode mode_ = io::Mode::kStereoMotion;
  bool configured_ = false;
  bool tracker_prior_ = true;
  std::uint16_t hk_period_frames_ = 0;
  StereoCamera<S> cam_;

  // Component slots (see the file comment).
  MotionEstimator<S> estimator_;
  MotionTracker<S> tracker_;
  EstimateResult<S> result_;
  Status last_estimate_status_ = Status::kNotInitialised;
  Status last_tracker_status_ = Status::kNotInitialised;

  // Mono pose slot (MONO_CONFIGURE, MONO_FRAME): the estimator, its configuration (kept for
  // RESET, which re-configures it) and the dynamics prior chain of estimate_separation.
  MonoPoseEstimator<S> mono_;
  MonoCamera<S> mono_cam_;
  MonoPoseConfig<S> mono_cfg_;
  Vec3<S> mono_markers_[cap::kMaxMarkers];     //!< [m] marker points in T, as configured
  Vec3<S> mono_rx_markers_[cap::kMaxMarkers];  //!< [m] markers of a MONO_CONFIGURE being checked
  std::size_t mono_n_ = 0;
  RigidBodyParams<S> mono_body_;
  S mono_dt_s_ = S(0);                    //!< [s] frame interval of the prediction
  std::uint32_t mono_rk4_steps_ = 1;
  bool mono_use_prior_ = true;
  Vec3<S> mono_omega0_TN_T_ = Vec3<S>::Zero();  //!< [rad/s] rate at the first frame
  Vec3<S> mono_prior0_rad_ = Vec3<S>::Zero();   //!< [rad] Krylov angles of the first frame's guess
  bool mono_have_prior0_ = false;
  RigidBodyState<S> mono_state_;          //!< the chain: last estimate (or prediction) + rate
  Vec3<S> mono_prior_rad_ = Vec3<S>::Zero();    //!< [rad] the next frame's prior
  bool mono_have_prior_ = false;
  bool mono_configured_ = false;
  MonoPoseResult<S> mono_result_;
  Vec2<S> mono_uv_[cap::kMaxMarkers];     //!< [px] pixels of the current MONO_FRAME
  bool mono_vis_[cap::kMaxMarkers] = {};

  // Relative-navigation filter slot (FILTER_CONFIGURE, FILTER_FRAME): the filter, its
  // configuration and initial conditions (kept for RESET, which re-initialises it), a scratch
  // filter that checks a FILTER_CONFIGURE before it replaces the running one, and the time of the
  // last frame (the next frame predicts over the difference).
  RelativeNavFilter<S> filter_;
  RelativeNavFilter<S> filter_rx_;
  RelativeNavConfig<S> filter_cfg_;
  /// What RelativeNavFilter::initialise takes, as FILTER_CONFIGURE sent it.
  struct FilterInit {
    Vec6<S> x0 = Vec6<S>::Zero();          //!< [m, m/s] initial [rho_N, rho_dot_N]
    Mat6<S> P0 = Mat6<S>::Identity();      //!< [m^2, m^2/s, m^2/s^2] initial covariance
    Vec3<S> r_chief_N = Vec3<S>::Zero();   //!< [m] chief ECI position at the first frame
    Vec3<S> v_chief_N = Vec3<S>::Zero();   //!< [m/s] chief ECI velocity at the first frame
    Mat3<S> dcm_CN = Mat3<S>::Identity();  //!< camera attitude
  };
  FilterInit filter_init_;
  bool filter_configured_ = false;
  bool filter_have_time_ = false;
  double filter_last_t_s_ = 0.0;              //!< [s] time of the last processed FILTER_FRAME

  // Link state.
  io::PacketFramer framer_;
  PipelineCounters counters_;
  std::uint16_t tm_seq_[6] = {0, 0, 0, 0, 0, 0};  //!< next sequence count per TM APID
  static constexpr std::size_t kTcSlots = 9;
  std::uint16_t tc_seq_[kTcSlots] = {};
  bool tc_seen_[kTcSlots] = {};

  // Buffers.
  Vec2<S> rows_[4][cap::kMaxLandmarks];  //!< uvL_t, uvR_t, uvL_t1, uvR_t1 of the current frame
  std::uint8_t payload_[io::kEstimatePayload] = {};
  std::uint8_t tx_[io::kAsmBytes + io::packet_bytes(io::kEstimatePayload)] = {};
  std::size_t tx_len_ = 0;
};

}  // namespace stereonav
