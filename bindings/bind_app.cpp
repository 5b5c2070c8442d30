// Binding of the flight pipeline (app/pipeline.hpp): stereonav.flight.Pipeline runs the very code
// of stereonav-fsw in process -- bytes of the packet stream in, telemetry packets out -- so the
// HIL driver's in-process target and the executable share one code path. Plus the CRC and the
// packet-format constants, for the driver and the tests.
#include <memory>
#include <string>
#include <vector>

#include "common.hpp"
#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/crc16.hpp"
#include "stereonav/io/packet_defs.hpp"
#include "stereonav/platform/cycles.hpp"

namespace stereonav {
namespace py_bind {

namespace {

struct PyPipeline {
  std::unique_ptr<Pipeline<double>> p = std::make_unique<Pipeline<double>>();
  std::vector<std::string> out;

  static void sink(void* ctx, const std::uint8_t* b, std::size_t n) {
    static_cast<PyPipeline*>(ctx)->out.emplace_back(reinterpret_cast<const char*>(b), n);
  }
  py::list take() {
    py::list l;
    for (const auto& s : out) l.append(py::bytes(s));
    out.clear();
    return l;
  }
};

py::dict stats_dict(const StageStats& s) {
  py::dict d;
  d["count"] = s.count;
  d["min"] = s.min;
  d["mean"] = s.mean();
  d["max"] = s.max;
  return d;
}

}  // namespace

void bind_app(py::module_& m) {
  py::class_<PyPipeline>(m, "Pipeline",
                         "The flight pipeline of stereonav-fsw, in process. feed(bytes) takes any piece of the\n"
                         "telecommand byte stream (sync marker + CCSDS space packets, docs/packets.md) and returns\n"
                         "the telemetry packets it produced, each as bytes (sync marker first).")
      .def(py::init([](bool cycle_clock) {
             auto p = std::make_unique<PyPipeline>();
             p->p->attach(&PyPipeline::sink, p.get(), cycle_clock ? &platform::cycles_now : nullptr);
             return p;
           }),
           py::kw_only(), py::arg("cycle_clock") = true,
           "cycle_clock: feed the per-stage counters from stereonav::platform::cycles_now (False: all 0).")
      .def("start", [](PyPipeline& s) { s.p->start(); return s.take(); }, "Emit the BOOT event, as the fsw does at launch.")
      .def("feed",
           [](PyPipeline& s, const py::bytes& data) {
             const std::string buf = data;
             s.p->receive(reinterpret_cast<const std::uint8_t*>(buf.data()), buf.size());
             return s.take();
           },
           py::arg("data"), "Bytes of the stream in; the telemetry packets they produced out (list of bytes).")
      .def("handle_packet",
           [](PyPipeline& s, const py::bytes& packet) {
             std::string buf(reinterpret_cast<const char*>(io::kAsm), io::kAsmBytes);
             buf += std::string(packet);
             s.p->receive(reinterpret_cast<const std::uint8_t*>(buf.data()), buf.size());
             return s.take();
           },
           py::arg("packet"), "One space packet (without the sync marker, which is prepended); its telemetry.")
      .def("end_of_stream", [](PyPipeline& s) { s.p->end_of_stream(); return s.take(); },
           "The stream ended: telemetry for what was left buffered (TRUNCATED, GARBAGE events).")
      .def_property_readonly("mode", [](const PyPipeline& s) { return static_cast<int>(s.p->mode()); })
      .def_property_readonly("configured", [](const PyPipeline& s) { return s.p->configured(); })
      // FILTER mode (paper 002): the pipeline's RelativeNavFilter slot.
      .def_property_readonly("filter_configured", [](const PyPipeline& s) { return s.p->filter_configured(); })
      .def_property_readonly("filter_x",
                             [](const PyPipeline& s) { return Eigen::Matrix<double, 6, 1>(s.p->filter().x()); },
                             "the pipeline filter's state [rho_N (m), rho_dot_N (m/s)] (6,)")
      .def_property_readonly("filter_P", [](const PyPipeline& s) { return Eigen::Matrix<double, 6, 6>(s.p->filter().P()); },
                             "the pipeline filter's covariance (6, 6)")
      .def_property_readonly("counters",
                             [](const PyPipeline& s) {
                               const PipelineCounters& c = s.p->counters();
                               py::dict d;
                               d["frames_received"] = c.frames_received;
                               d["frames_ok"] = c.frames_ok;
                               d["packets_accepted"] = c.packets_accepted;
                               d["packets_rejected"] = c.packets_rejected;
                               d["bytes_discarded"] = c.bytes_discarded;
                               d["events_emitted"] = c.events_emitted;
                               d["tc_sequence_gaps"] = c.tc_sequence_gaps;
                               return d;
                             })
      .def_property_readonly("cycles", [](const PyPipeline& s) {
        py::list l;
        for (std::size_t i = 0; i < kStageCount; ++i) l.append(stats_dict(s.p->cycles().stage[i]));
        return l;
      });

  m.def("crc16_ccitt",
        [](const py::bytes& data, std::uint16_t init) {
          const std::string b = data;
          return io::crc16_ccitt(reinterpret_cast<const std::uint8_t*>(b.data()), b.size(), init);
        },
        py::arg("data"), py::arg("init") = io::kCrc16Init, "The flight CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF).");

  m.def("packet_constants", []() {
    py::dict d;
    d["format_version"] = io::kPacketFormatVersion;
    d["asm"] = py::bytes(reinterpret_cast<const char*>(io::kAsm), io::kAsmBytes);
    d["max_packet_bytes"] = cap::kMaxPacketBytes;
    d["max_landmarks"] = cap::kMaxLandmarks;
    py::dict tc, tm, pl;
    tc["CONFIGURE"] = static_cast<int>(io::TcApid::kConfigure);
    tc["RESET"] = static_cast<int>(io::TcApid::kReset);
    tc["SET_MODE"] = static_cast<int>(io::TcApid::kSetMode);
    tc["REQUEST_HK"] = static_cast<int>(io::TcApid::kRequestHk);
    tc["FRAME"] = static_cast<int>(io::TcApid::kFrame);
    tc["MONO_CONFIGURE"] = static_cast<int>(io::TcApid::kMonoConfigure);
    tc["MONO_FRAME"] = static_cast<int>(io::TcApid::kMonoFrame);
    tc["FILTER_CONFIGURE"] = static_cast<int>(io::TcApid::kFilterConfigure);
    tc["FILTER_FRAME"] = static_cast<int>(io::TcApid::kFilterFrame);
    tm["ESTIMATE"] = static_cast<int>(io::TmApid::kEstimate);
    tm["EVENT"] = static_cast<int>(io::TmApid::kEvent);
    tm["CYCLES"] = static_cast<int>(io::TmApid::kCycles);
    tm["HOUSEKEEPING"] = static_cast<int>(io::TmApid::kHousekeeping);
    tm["MONO_ESTIMATE"] = static_cast<int>(io::TmApid::kMonoEstimate);
    tm["FILTER_ESTIMATE"] = static_cast<int>(io::TmApid::kFilterEstimate);
    pl["CONFIGURE"] = io::kConfigurePayload;
    pl["FRAME_HEADER"] = io::kFrameHeaderPayload;
    pl["FRAME_ROW"] = io::kFrameRowBytes;
    pl["ESTIMATE"] = io::kEstimatePayload;
    pl["EVENT"] = io::kEventPayload;
    pl["CYCLES"] = io::kCyclesPayload;
    pl["HOUSEKEEPING"] = io::kHousekeepingPayload;
    pl["MONO_CONFIGURE_HEADER"] = io::kMonoConfigureHeaderPayload;
    pl["MONO_MARKER"] = io::kMonoMarkerBytes;
    pl["MONO_FRAME_HEADER"] = io::kMonoFrameHeaderPayload;
    pl["MONO_ROW"] = io::kMonoRowBytes;
    pl["MONO_ESTIMATE"] = io::kMonoEstimatePayload;
    pl["FILTER_CONFIGURE"] = io::kFilterConfigurePayload;
    pl["FILTER_FRAME"] = io::kFilterFramePayload;
    pl["FILTER_ESTIMATE"] = io::kFilterEstimatePayload;
    d["tc_apid"] = tc;
    d["tm_apid"] = tm;
    d["payload_bytes"] = pl;
    py::dict ev;
    const std::pair<const char*, io::EventCode> codes[] = {
        {"BOOT", io::EventCode::kBoot}, {"CONFIGURED", io::EventCode::kConfigured},
        {"CONFIG_REJECTED", io::EventCode::kConfigRejected}, {"RESET_DONE", io::EventCode::kResetDone},
        {"MODE_CHANGED", io::EventCode::kModeChanged}, {"MODE_UNAVAILABLE", io::EventCode::kModeUnavailable},
        {"NOT_CONFIGURED", io::EventCode::kNotConfigured}, {"FRAME_REJECTED", io::EventCode::kFrameRejected},
        {"BAD_PARAMETER", io::EventCode::kBadParameter}, {"GARBAGE", io::EventCode::kGarbage},
        {"BAD_CRC", io::EventCode::kBadCrc}, {"BAD_LENGTH", io::EventCode::kBadLength},
        {"UNKNOWN_APID", io::EventCode::kUnknownApid}, {"TRUNCATED", io::EventCode::kTruncated},
        {"BAD_HEADER", io::EventCode::kBadHeader}, {"MODE_MISMATCH", io::EventCode::kModeMismatch}};
    for (const auto& c : codes) ev[c.first] = static_cast<int>(c.second);
    d["events"] = ev;
    return d;
  }, "APIDs, event codes, payload sizes and the sync marker of the flight packet format.");
}

}  // namespace py_bind
}  // namespace stereonav
