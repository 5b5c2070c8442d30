// Cycle counters: the parts that are not one instruction (see cycles.hpp for the table).
#include "stereonav/platform/cycles.hpp"

#if defined(STEREONAV_CYCLES_AARCH64) && defined(__linux__)
#include <setjmp.h>
#include <signal.h>
#endif

namespace stereonav {
namespace platform {

bool cycles_init() {
#if defined(STEREONAV_CYCLES_CORTEX_M)
  // ARMv7-M ARM C1.6.5: TRCENA must be set before the DWT registers can be written; on the
  // Cortex-M7 the DWT also has a CoreSight software lock, opened by writing the key to LAR.
  dwt::reg(dwt::kDemcr) |= dwt::kDemcrTrcena;
  dwt::reg(dwt::kLar) = dwt::kLarKey;
  if ((dwt::reg(dwt::kCtrl) & dwt::kCtrlNocyccnt) != 0u) return false;
  dwt::reg(dwt::kCyccnt) = 0u;
  dwt::reg(dwt::kCtrl) |= dwt::kCtrlCyccntena;
  return true;
#else
  return true;
#endif
}

std::uint64_t cycles_frequency_hz() {
#if defined(STEREONAV_CYCLES_AARCH64) && !defined(STEREONAV_AARCH64_PMCCNTR)
  std::uint64_t f;
  __asm__ __volatile__("mrs %0, cntfrq_el0" : "=r"(f));
  return f;
#elif defined(STEREONAV_CYCLES_FALLBACK)
  return 1000000000ull;
#else
  return 0;
#endif
}

#if defined(STEREONAV_CYCLES_AARCH64) && defined(__linux__)
namespace {
// The probe's jump buffer: only live between sigaction() and its restore in pmccntr_user_access.
sigjmp_buf g_probe_env;
extern "C" void probe_sigill(int) { siglongjmp(g_probe_env, 1); }
}  // namespace
#endif

bool pmccntr_user_access() {
#if defined(STEREONAV_CYCLES_AARCH64) && defined(__linux__)
  struct sigaction sa {}, old {};
  sa.sa_handler = probe_sigill;
  sigemptyset(&sa.sa_mask);
  if (sigaction(SIGILL, &sa, &old) != 0) return false;
  volatile bool readable = false;  // volatile: read after a siglongjmp
  if (sigsetjmp(g_probe_env, 1) == 0) {
    std::uint64_t v;
    __asm__ __volatile__("mrs %0, pmccntr_el0" : "=r"(v) : : "memory");
    (void)v;
    readable = true;
  }
  (void)sigaction(SIGILL, &old, nullptr);
  return readable;
#else
  return false;
#endif
}

}  // namespace platform
}  // namespace stereonav
