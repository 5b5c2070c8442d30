// libFuzzer harness: the whole flight pipeline (app/pipeline.hpp, the code of stereonav-fsw) on
// byte-chosen sequences of up to 24 telecommands, well formed and corrupted:
//   CONFIGURE  good (fast or paper method, small DE, any seed) or with fields from the bytes
//              (out-of-range counts, NaN/Inf/huge reals, unknown method codes);
//   FRAME      a synthetic debris pair (seed, range, landmarks, w from the bytes) at a time that
//              normally advances, sometimes stalls, goes back, jumps or is NaN; rows made NaN,
//              Inf, huge or duplicated; zero rows; a count field that disagrees with the rows;
//   RESET, SET_MODE (any mode byte), REQUEST_HK;
//   link damage: raw bytes from the input, a packet cut short, a flipped bit.
// Properties checked on every input:
//  * nothing crashes (ASan, UBSan) and receive() returns kOk;
//  * every telemetry packet is well formed: sync marker, telemetry header, length field = size,
//    a known TM APID with its payload size, a valid CRC;
//  * every ESTIMATE carries finite increment, covariance and tracker fields, and its status is
//    kOk only if the pipeline counted the frame as ok;
//  * the tracker state stays finite;
//  * the same stream fed in reads of 1..512 bytes gives identical telemetry (split invariance and
//    determinism: a second pipeline configured alike gives the same bits).
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

#include "fuzz_input.hpp"
#include "stereonav/app/pipeline.hpp"
#include "support/packet_streams.hpp"

using namespace stereonav;
using namespace stereonav::io;
using namespace stereonav::testing_packets;
using stereonav::fuzz::FuzzInput;

namespace {

struct Run {
  std::vector<Bytes> tm;
  static void write(void* ctx, const std::uint8_t* b, std::size_t n) { static_cast<Run*>(ctx)->tm.emplace_back(b, b + n); }
};

Bytes good_configure(FuzzInput& in, std::uint16_t seq) {
  const std::uint64_t seed = in.u64() % 1000;
  const std::uint16_t hk_period = static_cast<std::uint16_t>(in.u8() % 4);
  Bytes p = configure_payload(bench::debris_camera(), seed, hk_period);
  put_u32(p.data() + 40, in.in(1, 100));  // RANSAC iterations: few, so that the fuzzer runs many inputs
  if (in.coin(4)) {  // paper method: DE inside RANSAC, kept small so that an input stays fast
    put_u8(p.data() + 32, 1);
    put_u32(p.data() + 40, in.in(1, 30));
    put_u32(p.data() + 48, in.in(4, 12));
    put_u32(p.data() + 52, in.in(1, 15));
  }
  if (in.coin(3)) put_u8(p.data() + 33, 0);             // weighted refinement
  if (in.coin(3)) put_u8(p.data() + 34, 0);             // no tracker prior
  if (in.coin(3)) put_u8(p.data() + 35, in.in(1, 4));   // K
  if (in.coin(3)) put_u32(p.data() + 36, in.in(3, 8));  // sample size
  if (in.coin(3)) {                                      // the cost bounds
    put_u16(p.data() + 122, static_cast<std::uint16_t>(in.in(6, 256)));
    put_f64(p.data() + 124, in.uniform(0.0, 1.0));
  }
  return tc_packet(0x010, seq, p);
}

Bytes bad_configure(FuzzInput& in, std::uint16_t seq) {
  Bytes p = configure_payload(bench::debris_camera(), 1);
  const std::size_t edits = in.in(1, 4);
  for (std::size_t e = 0; e < edits; ++e) {
    const std::size_t field = in.u8() % 23;
    static const std::size_t f64_off[] = {0, 8, 16, 24, 56, 64, 72, 80, 88, 104, 112, 124};
    static const std::size_t u32_off[] = {36, 40, 44, 48, 52};
    static const std::size_t u8_off[] = {32, 33, 34, 35};
    if (field < 12) put_f64(p.data() + f64_off[field], in.value(-10.0, 1e4));
    else if (field < 17) put_u32(p.data() + u32_off[field - 12], in.coin(2) ? in.u32() : in.in(0, 2000));
    else if (field < 21) put_u8(p.data() + u8_off[field - 17], in.u8());
    else if (field < 22) put_u16(p.data() + (in.coin(2) ? 120 : 122), static_cast<std::uint16_t>(in.u32()));
    else put_u64(p.data() + 96, in.u64());
  }
  return tc_packet(0x010, seq, p);
}

Bytes frame(FuzzInput& in, std::uint16_t seq, double& t_s, bench::PairData& d) {
  Prng rng(in.u32());
  const std::size_t landmarks = in.in(0, 40);
  const double w = in.uniform(0.3, 1.0);
  bench::make_pair(rng, in.uniform(8.0, 40.0), landmarks, w, d);
  const std::uint8_t time_op = in.u8() % 16;
  if (time_op == 0) t_s -= in.uniform(0.0, 1.0);                // backwards
  else if (time_op == 1) {}                                     // stalls
  else if (time_op == 2) t_s = in.edge();                       // NaN, Inf, huge, 0
  else if (time_op == 3) t_s += in.uniform(0.0, 100.0);         // jumps
  else t_s += 0.1;
  const std::size_t ops = in.coin(2) ? 0 : in.in(1, 6);
  for (std::size_t o = 0; o < ops && d.n > 0; ++o) {
    const std::size_t i = in.u8() % d.n, k = in.u8() % 4, c = in.u8() % 2;
    Vec2<double>* col[4] = {d.l0, d.r0, d.l1, d.r1};
    switch (in.u8() % 4) {
      case 0: col[k][i](c) = in.edge(); break;                  // NaN / Inf / huge / 0
      case 1: col[k][i](c) = in.value(-1e6, 1e6); break;        // anywhere, raw bits too
      case 2:                                                   // duplicate one row over many
        for (std::size_t j = i; j < d.n; j += 1 + in.u8() % 4)
          for (int q = 0; q < 4; ++q) col[q][j] = col[q][i];
        break;
      default: d.n = in.u8() % (d.n + 1); break;                // fewer rows
    }
  }
  std::size_t rows = d.n;
  std::uint16_t declared = static_cast<std::uint16_t>(rows);
  if (in.coin(16)) declared = static_cast<std::uint16_t>(in.u32());  // count field disagrees
  return tc_packet(0x020, seq, frame_payload(seq, t_s, d, rows, declared));
}

Bytes build_stream(FuzzInput& in) {
  static bench::PairData d;  // 16 KB: static, rebuilt per frame
  Bytes s;
  double t_s = 0.0;
  std::uint16_t seq = 0;
  const std::size_t commands = in.in(1, 24);
  std::size_t frames = 0;
  for (std::size_t c = 0; c < commands && in.remaining() > 0; ++c, seq = static_cast<std::uint16_t>((seq + 1) % 16384)) {
    const std::uint8_t op = in.u8() % 12;
    Bytes pkt;
    if (op == 0 || (c == 0 && op < 6)) pkt = good_configure(in, seq);
    else if (op == 1) pkt = bad_configure(in, seq);
    else if (op <= 6) {
      if (frames++ >= 6) continue;  // bound the work per input
      pkt = frame(in, seq, t_s, d);
    } else if (op == 7) pkt = tc_packet(0x011, seq, Bytes());
    else if (op == 8) pkt = tc_packet(0x012, seq, Bytes{in.coin(2) ? std::uint8_t(1) : in.u8()});
    else if (op == 9) pkt = tc_packet(0x013, seq, Bytes());
    else if (op == 10) {  // raw bytes from the input (possibly sync markers, headers)
      const std::size_t n = in.in(0, 64);
      for (std::size_t i = 0; i < n; ++i) pkt.push_back(in.u8());
    } else {  // damage the last packet: cut it or flip a bit
      if (s.empty()) continue;
      if (in.coin(2)) s.resize(s.size() - in.u8() % std::min<std::size_t>(s.size(), 200));
      else {
        const std::size_t at = s.size() - 1 - in.u32() % s.size();
        s[at] ^= static_cast<std::uint8_t>(1u << (in.u8() % 8));
      }
    }
    append(s, pkt);
  }
  return s;
}

void check(const Run& r, const Pipeline<double>& p) {
  std::uint32_t ok_estimates = 0;
  for (const Bytes& t : r.tm) {
    STEREONAV_FUZZ_CHECK(tm_well_formed(t));
    if (tm_apid(t) == static_cast<std::uint16_t>(TmApid::kEstimate)) {
      STEREONAV_FUZZ_CHECK(estimate_fields_finite(t));
      ok_estimates += get_u8(tm_payload(t) + 13) == static_cast<std::uint8_t>(Status::kOk);
    }
  }
  STEREONAV_FUZZ_CHECK(ok_estimates == p.counters().frames_ok);
  const TrackerState<double>& s = p.tracker_state();
  STEREONAV_FUZZ_CHECK(all_finite(s.omega_TC_C) && all_finite(s.omega_cov) && all_finite(s.r_centroid_C) &&
                       all_finite(s.centroid_cov) && std::isfinite(s.confidence));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  FuzzInput in(data, size);
  const Bytes s = build_stream(in);
  Run a, b;
  auto pa = std::make_unique<Pipeline<double>>();
  auto pb = std::make_unique<Pipeline<double>>();
  STEREONAV_FUZZ_CHECK(pa->attach(&Run::write, &a, nullptr) == Status::kOk);
  STEREONAV_FUZZ_CHECK(pb->attach(&Run::write, &b, nullptr) == Status::kOk);
  pa->start();
  pb->start();
  STEREONAV_FUZZ_CHECK(pa->receive(s.data(), s.size()) == Status::kOk);
  pa->end_of_stream();
  // The second pipeline gets the stream in reads of 1..512 bytes (drawn from the stream's length:
  // deterministic per input), so packets straddle reads everywhere.
  Prng cut(0x5EED0000u + s.size());
  for (std::size_t i = 0; i < s.size();) {
    const std::size_t n = std::min<std::size_t>(1 + cut.below(512), s.size() - i);
    STEREONAV_FUZZ_CHECK(pb->receive(s.data() + i, n) == Status::kOk);
    i += n;
  }
  pb->end_of_stream();
  check(a, *pa);
  STEREONAV_FUZZ_CHECK(a.tm == b.tm);
  return 0;
}
