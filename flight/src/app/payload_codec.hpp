// Eigen vectors and matrices in and out of packet payloads (big-endian f64, docs/packets.md), for
// the pipeline's encoders and decoders (pipeline.cpp, pipeline_mono.cpp, pipeline_filter.cpp).
#pragma once

#include <cstdint>

#include "stereonav/core/types.hpp"
#include "stereonav/io/byte_order.hpp"
#include "stereonav/io/packet_defs.hpp"

namespace stereonav {
namespace io {
namespace codec {

/// Three f64 at p.
template <typename S>
Vec3<S> get_vec3(const std::uint8_t* p) {
  return Vec3<S>(static_cast<S>(get_f64(p)), static_cast<S>(get_f64(p + 8)), static_cast<S>(get_f64(p + 16)));
}
/// The codec's loops run rows() x cols() times: only fixed-size matrices of at most 9 x 9 (the
/// packets carry 3-vectors, 3x3 attitudes, 6-vectors and 6x6 covariances), checked at compile time.
template <typename M>
constexpr bool fixed_small() {
  return M::RowsAtCompileTime > 0 && M::ColsAtCompileTime > 0 && M::RowsAtCompileTime <= 9 &&
         M::ColsAtCompileTime <= 9;
}
/// A fixed-size matrix (or vector) as rows() x cols() f64, row by row.
template <typename M>
void put_dense(std::uint8_t* p, const M& m) {
  static_assert(fixed_small<M>(), "fixed-size, at most 9 x 9");
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j) put_f64(p + 8 * (m.cols() * i + j), static_cast<double>(m(i, j)));
}
/// Read a fixed-size matrix (or vector) written by put_dense.
template <typename M>
void get_dense(const std::uint8_t* p, M& m) {
  static_assert(fixed_small<M>(), "fixed-size, at most 9 x 9");
  for (int i = 0; i < m.rows(); ++i)
    for (int j = 0; j < m.cols(); ++j)
      m(i, j) = static_cast<typename M::Scalar>(get_f64(p + 8 * (m.cols() * i + j)));
}
/// Upper triangle of a symmetric N x N matrix, row by row: N (N + 1) / 2 f64.
template <typename M>
void put_upper(std::uint8_t* p, const M& m) {
  static_assert(fixed_small<M>(), "fixed-size, at most 9 x 9");
  int k = 0;
  for (int i = 0; i < m.rows(); ++i)
    for (int j = i; j < m.cols(); ++j) put_f64(p + 8 * k++, static_cast<double>(m(i, j)));
}
/// The symmetric matrix of an upper triangle written by put_upper.
template <typename M>
void get_upper(const std::uint8_t* p, M& m) {
  static_assert(fixed_small<M>(), "fixed-size, at most 9 x 9");
  int k = 0;
  for (int i = 0; i < m.rows(); ++i)
    for (int j = i; j < m.cols(); ++j) {
      m(i, j) = static_cast<typename M::Scalar>(get_f64(p + 8 * k++));
      m(j, i) = m(i, j);
    }
}

/// The head every estimate packet (ESTIMATE, MONO_ESTIMATE, FILTER_ESTIMATE) starts with:
/// frame_id (u32, offset 0), t_s [s] (f64, offset 4), mode (u8, offset 12).
inline void put_estimate_head(std::uint8_t* b, std::uint32_t frame_id, double t_s, Mode mode) {
  put_u32(b + 0, frame_id);
  put_f64(b + 4, t_s);
  put_u8(b + 12, static_cast<std::uint8_t>(mode));
}

}  // namespace codec
}  // namespace io
}  // namespace stereonav
