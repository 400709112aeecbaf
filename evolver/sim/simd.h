#pragma once
// Internal: the 4-wide double vectors of the simulation's AVX code paths. Not a public header.
// Each AVX path does the same multiplies and adds in the same order as its portable twin, and the
// files using them are compiled with -ffp-contract=off (evolver/CMakeLists.txt), so both give the
// same bits; functions using these are marked __attribute__((target("avx"))) and chosen at run
// time with avx_available() (false where SOFTGAIT_HAVE_AVX_PATH is not defined).
#include <cstring>

#if defined(__x86_64__) || defined(__i386__)
#define SOFTGAIT_HAVE_AVX_PATH 1

namespace softgait::evolve::detail::simd {

typedef double v4d __attribute__((vector_size(32)));

__attribute__((target("avx"))) inline v4d load(const double* p) {
  v4d v;
  std::memcpy(&v, p, sizeof v);
  return v;
}
__attribute__((target("avx"))) inline void store(double* p, v4d v) { std::memcpy(p, &v, sizeof v); }

/// Whether this CPU runs the AVX paths.
inline bool avx_available() {
  static const bool avx = __builtin_cpu_supports("avx");
  return avx;
}

}  // namespace softgait::evolve::detail::simd
#else
namespace softgait::evolve::detail::simd {
inline bool avx_available() { return false; }
}  // namespace softgait::evolve::detail::simd
#endif
