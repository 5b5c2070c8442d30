// Counting allocation hooks for the tests that prove a bound on heap use: the no-heap test of the
// flight core (tests/cpp/noalloc) and the front-end's allocation count (tests/cpp/vision).
// Eigen and OpenCV call malloc directly, so operator new alone would miss them: this header
// interposes malloc, calloc, realloc, posix_memalign, aligned_alloc, memalign and the global
// operator new with versions that count while `alloc_hooks::counting` is set, and forward to
// glibc's own entry points. It defines those functions, so include it in exactly one translation
// unit of an executable (its main file), and never in a sanitizer build (ASan owns malloc there).
#pragma once

#include <atomic>
#include <cstddef>
#include <cstdlib>
#include <new>

extern "C" {
void* __libc_malloc(std::size_t);
void* __libc_calloc(std::size_t, std::size_t);
void* __libc_realloc(void*, std::size_t);
void* __libc_memalign(std::size_t, std::size_t);
void __libc_free(void*);
}

namespace alloc_hooks {
// Allocations seen while counting was on.
inline std::atomic<long> allocs{0};
// Off at start-up: static constructors and the C++ runtime allocate before main.
inline std::atomic<bool> counting{false};
inline void note() {
  if (counting.load(std::memory_order_relaxed)) allocs.fetch_add(1, std::memory_order_relaxed);
}
}  // namespace alloc_hooks

extern "C" void* malloc(std::size_t n) {
  alloc_hooks::note();
  return __libc_malloc(n);
}
extern "C" void* calloc(std::size_t a, std::size_t b) {
  alloc_hooks::note();
  return __libc_calloc(a, b);
}
extern "C" void* realloc(void* p, std::size_t n) {
  alloc_hooks::note();
  return __libc_realloc(p, n);
}
extern "C" int posix_memalign(void** p, std::size_t a, std::size_t n) {
  alloc_hooks::note();
  *p = __libc_memalign(a, n);
  return *p ? 0 : 12;  // ENOMEM
}
extern "C" void* aligned_alloc(std::size_t a, std::size_t n) {
  alloc_hooks::note();
  return __libc_memalign(a, n);
}
extern "C" void* memalign(std::size_t a, std::size_t n) {
  alloc_hooks::note();
  return __libc_memalign(a, n);
}
extern "C" void free(void* p) { __libc_free(p); }
void* operator new(std::size_t n) {
  alloc_hooks::note();
  void* p = __libc_malloc(n ? n : 1);
  if (!p) std::abort();
  return p;
}
void* operator new[](std::size_t n) { return operator new(n); }
void operator delete(void* p) noexcept { __libc_free(p); }
void operator delete[](void* p) noexcept { __libc_free(p); }
void operator delete(void* p, std::size_t) noexcept { __libc_free(p); }
void operator delete[](void* p, std::size_t) noexcept { __libc_free(p); }
