// Cortex-M7 link test of the flight pipeline (issue 9): the packet framer, the telecommand
// dispatcher, the estimator + tracker, mono pose and relative-navigation filter slots and the
// telemetry encoders in a bare-metal image
// (float scalar, static storage, no clock: the CYCLES packet then reports clock source 0).
// On a board, a UART driver would call receive() with the bytes it got and the writer would
// queue the telemetry for transmission.
#include <cstdint>

#include "stereonav/app/pipeline.hpp"
#include "stereonav/io/space_packet.hpp"

namespace {
stereonav::Pipeline<float> g_pipeline;
volatile std::uint32_t g_tm_bytes = 0;
volatile std::uint8_t g_rx[32] = {0};
std::uint8_t g_tx[64];

void uart_write(void*, const std::uint8_t*, std::size_t n) { g_tm_bytes = g_tm_bytes + static_cast<std::uint32_t>(n); }
}  // namespace

int main() {
  using namespace stereonav;
  g_pipeline.attach(&uart_write, nullptr, nullptr);
  g_pipeline.start();
  // A RESET and a REQUEST_HK telecommand, then whatever the (volatile) receive buffer holds.
  std::size_t n = 0;
  if (ok(io::encode_packet(io::kPacketTypeTc, 0x011, 0, nullptr, 0, g_tx, sizeof(g_tx), n))) g_pipeline.receive(g_tx, n);
  if (ok(io::encode_packet(io::kPacketTypeTc, 0x013, 0, nullptr, 0, g_tx, sizeof(g_tx), n))) g_pipeline.receive(g_tx, n);
  // SET_MODE FILTER (the relative-navigation filter slot, paper 002), then the received bytes
  // (a FILTER_CONFIGURE and FILTER_FRAMEs on a board).
  const std::uint8_t filter_mode[1] = {static_cast<std::uint8_t>(io::Mode::kFilter)};
  if (ok(io::encode_packet(io::kPacketTypeTc, 0x012, 0, filter_mode, 1, g_tx, sizeof(g_tx), n))) g_pipeline.receive(g_tx, n);
  std::uint8_t rx[32];
  for (std::size_t i = 0; i < sizeof(rx); ++i) rx[i] = g_rx[i];
  g_pipeline.receive(rx, sizeof(rx));
  g_pipeline.end_of_stream();
  return (g_tm_bytes > 0 && g_pipeline.mode() == io::Mode::kFilter) ? 0 : 1;
}
