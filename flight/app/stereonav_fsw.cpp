// stereonav-fsw: the flight executable. Reads telecommands and measurement frames as CCSDS space
// packets from stdin (or a serial device / pty with --device PATH, put in raw mode), runs them
// through the flight pipeline (app/pipeline.hpp) and writes telemetry packets to stdout (or the
// device). Packet format: docs/packets.md. Hosted only (POSIX); every buffer is static and the
// pipeline object is constructed once, before main.
//
//   stereonav-fsw                      stdin -> stdout, exits at end of input
//   stereonav-fsw --device /dev/pts/3  one tty for both directions, exits when it hangs up
#include <fcntl.h>
#include <signal.h>
#include <termios.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

#include "stereonav/app/pipeline.hpp"
#include "stereonav/core/types.hpp"
#include "stereonav/platform/cycles.hpp"

namespace {

using stereonav::real_t;

stereonav::Pipeline<real_t> g_pipeline;  // the one pipeline object (static storage)
std::uint8_t g_rx[4096];                 // receive chunk
int g_out_fd = STDOUT_FILENO;
bool g_out_failed = false;

// Telemetry sink: write every byte (bounded retries on EINTR/EAGAIN); a dead reader stops output.
void write_all(void*, const std::uint8_t* bytes, std::size_t n) {
  std::size_t off = 0;
  for (int tries = 0; off < n && !g_out_failed && tries < 100000; ++tries) {
    const ssize_t w = ::write(g_out_fd, bytes + off, n - off);
    if (w > 0) {
      off += static_cast<std::size_t>(w);
    } else if (w < 0 && errno != EINTR && errno != EAGAIN) {
      g_out_failed = true;
    }
  }
}

// Raw mode on a tty: no echo, no line discipline, 8 data bits, reads return as bytes arrive.
bool make_raw(int fd) {
  termios t;
  if (::tcgetattr(fd, &t) != 0) return false;
  ::cfmakeraw(&t);
  t.c_cc[VMIN] = 1;
  t.c_cc[VTIME] = 0;
  return ::tcsetattr(fd, TCSANOW, &t) == 0;
}

int usage(int code) {
  std::fprintf(code ? stderr : stdout,
               "usage: stereonav-fsw [--device PATH]\n"
               "  Telecommands and frames in, telemetry out, as CCSDS space packets (docs/packets.md).\n"
               "  Without --device: stdin -> stdout until end of input.\n"
               "  --device PATH: a serial device or pty (raw mode), both directions, until it hangs up.\n");
  return code;
}

}  // namespace

int main(int argc, char** argv) {
  const char* device = nullptr;
  for (int i = 1; i < argc; ++i) {
    if (std::strcmp(argv[i], "--device") == 0 && i + 1 < argc) {
      device = argv[++i];
    } else if (std::strcmp(argv[i], "--help") == 0 || std::strcmp(argv[i], "-h") == 0) {
      return usage(0);
    } else {
      std::fprintf(stderr, "stereonav-fsw: unknown argument '%s'\n", argv[i]);
      return usage(2);
    }
  }
  ::signal(SIGPIPE, SIG_IGN);
  int in_fd = STDIN_FILENO;
  if (device != nullptr) {
    in_fd = ::open(device, O_RDWR | O_NOCTTY);
    if (in_fd < 0) {
      std::fprintf(stderr, "stereonav-fsw: cannot open %s: %s\n", device, std::strerror(errno));
      return 1;
    }
    if (::isatty(in_fd) && !make_raw(in_fd)) {
      std::fprintf(stderr, "stereonav-fsw: cannot set raw mode on %s: %s\n", device, std::strerror(errno));
      return 1;
    }
    g_out_fd = in_fd;
  }
  if (!stereonav::ok(g_pipeline.attach(&write_all, nullptr, &stereonav::platform::cycles_now))) return 1;
  g_pipeline.start();
  // The main loop: one read, then the pipeline; ends at end of input, a hang-up or a dead reader.
  for (;;) {
    const ssize_t n = ::read(in_fd, g_rx, sizeof(g_rx));
    if (n > 0) {
      g_pipeline.receive(g_rx, static_cast<std::size_t>(n));
      if (g_out_failed) break;
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    break;  // 0: end of file; EIO: the pty's other side closed
  }
  g_pipeline.end_of_stream();
  if (device != nullptr) ::close(in_fd);
  return g_out_failed ? 1 : 0;
}
