// One cycle-counter interface for every target of the flight software (issue 9, item 3). The
// counter is selected at compile time by the target architecture:
//
//   x86-64            RDTSC: the invariant time-stamp counter, "cycles" at the nominal clock.
//   aarch64 (default) CNTVCT_EL0: the generic timer's virtual count, "timer ticks" at CNTFRQ_EL0
//                     (tens of MHz, not the CPU clock). Always readable from EL0 under Linux.
//   aarch64 with      PMCCNTR_EL0: the PMU cycle counter, "cycles". Reading it from EL0 traps
//   STEREONAV_AARCH64_PMCCNTR   (SIGILL) unless the kernel/firmware set PMUSERENR_EL0.EN, which
//                     ordinary Linux and qemu-user do not; so it is opt-in (CMake option of the
//                     same name), and pmccntr_user_access() tells, without crashing, whether a
//                     Linux process may read it.
//   Cortex-M (ARMv7-M/ARMv8-M mainline) DWT->CYCCNT, 32 bits, "cycles"; cycles_init() enables it
//                     the documented way (DEMCR.TRCENA, DWT LAR unlock on Cortex-M7, CYCCNTENA),
//                     with raw register addresses (no CMSIS).
//   anything else     CLOCK_MONOTONIC in nanoseconds, "ns" (a portable fallback).
//
// Differences must go through cycles_elapsed(): on Cortex-M the 32-bit CYCCNT wraps (every 7.2 s
// at 600 MHz) and the difference is taken modulo 2^32, exact for intervals shorter than that.
#pragma once

#include <cstdint>

#if defined(__x86_64__) || defined(_M_X64)
#include <x86intrin.h>
#define STEREONAV_CYCLES_X86_64 1
#elif defined(__aarch64__)
#define STEREONAV_CYCLES_AARCH64 1
#elif defined(__ARM_ARCH_PROFILE) && (__ARM_ARCH_PROFILE == 'M') && !defined(__ARM_ARCH_6M__)
#define STEREONAV_CYCLES_CORTEX_M 1
#else
#include <time.h>
#define STEREONAV_CYCLES_FALLBACK 1
#endif

namespace stereonav {
namespace platform {

#if defined(STEREONAV_CYCLES_CORTEX_M)
namespace dwt {
// ARMv7-M Architecture Reference Manual, C1.6 (Debug Exception and Monitor Control Register) and
// C1.8 (Data Watchpoint and Trace unit); Cortex-M7 TRM 3.2 (CoreSight lock access register).
constexpr std::uintptr_t kDemcr = 0xE000EDFCu;       //!< CoreDebug->DEMCR
constexpr std::uint32_t kDemcrTrcena = 1u << 24;     //!< TRCENA: enable DWT and ITM
constexpr std::uintptr_t kCtrl = 0xE0001000u;        //!< DWT->CTRL
constexpr std::uint32_t kCtrlCyccntena = 1u << 0;    //!< CYCCNTENA
constexpr std::uint32_t kCtrlNocyccnt = 1u << 25;    //!< NOCYCCNT: no cycle counter implemented
constexpr std::uintptr_t kCyccnt = 0xE0001004u;      //!< DWT->CYCCNT
constexpr std::uintptr_t kLar = 0xE0001FB0u;         //!< DWT->LAR (Cortex-M7 software lock)
constexpr std::uint32_t kLarKey = 0xC5ACCE55u;       //!< CoreSight unlock key
inline volatile std::uint32_t& reg(std::uintptr_t a) { return *reinterpret_cast<volatile std::uint32_t*>(a); }
}  // namespace dwt
#endif

/// Enable the counter where that takes a register write (Cortex-M: DWT). Call once at start-up.
/// Returns false where the target has no usable counter (Cortex-M without CYCCNT).
bool cycles_init();

/// The current count (see the table at the top of this file for its unit per target).
inline std::uint64_t cycles_now() {
#if defined(STEREONAV_CYCLES_X86_64)
  return static_cast<std::uint64_t>(__rdtsc());
#elif defined(STEREONAV_CYCLES_AARCH64)
  std::uint64_t v;
#if defined(STEREONAV_AARCH64_PMCCNTR)
  __asm__ __volatile__("isb\n\tmrs %0, pmccntr_el0" : "=r"(v) : : "memory");
#else
  // The ISB keeps the read from being hoisted above earlier instructions (ARM ARM D11.2.2).
  __asm__ __volatile__("isb\n\tmrs %0, cntvct_el0" : "=r"(v) : : "memory");
#endif
  return v;
#elif defined(STEREONAV_CYCLES_CORTEX_M)
  return dwt::reg(dwt::kCyccnt);
#else
  timespec ts{};
  (void)clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<std::uint64_t>(ts.tv_sec) * 1000000000ull + static_cast<std::uint64_t>(ts.tv_nsec);
#endif
}

/// Count between two readings of cycles_now(), start first (modulo 2^32 on Cortex-M).
inline std::uint64_t cycles_elapsed(std::uint64_t start, std::uint64_t end) {
#if defined(STEREONAV_CYCLES_CORTEX_M)
  return static_cast<std::uint32_t>(static_cast<std::uint32_t>(end) - static_cast<std::uint32_t>(start));
#else
  return end - start;
#endif
}

/// Unit of cycles_now(): "cycles", "timer ticks" (aarch64 generic timer) or "ns" (fallback).
constexpr const char* cycles_unit() {
#if defined(STEREONAV_CYCLES_AARCH64) && !defined(STEREONAV_AARCH64_PMCCNTR)
  return "timer ticks";
#elif defined(STEREONAV_CYCLES_FALLBACK)
  return "ns";
#else
  return "cycles";
#endif
}

/// Counter frequency in Hz where the hardware states it (aarch64 generic timer: CNTFRQ_EL0;
/// fallback: 1e9); 0 where it is the CPU clock and not known to software (x86 TSC, PMCCNTR, DWT).
std::uint64_t cycles_frequency_hz();

/// aarch64 Linux: whether this process may read PMCCNTR_EL0 (PMUSERENR_EL0.EN set). Probed by one
/// read under a temporary SIGILL handler, so it cannot crash; call it at initialisation, before
/// other threads exist (it swaps the process's SIGILL disposition for the duration of the read).
/// false on every other target.
bool pmccntr_user_access();

}  // namespace platform
}  // namespace stereonav
