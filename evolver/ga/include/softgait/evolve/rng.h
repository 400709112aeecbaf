#pragma once
/// The evolver's pinned random numbers: std::mt19937_64 (bit-identical in every standard library)
/// with our own uniform and normal draws (std:: distributions differ between library versions).
/// Every stream is seeded from a tuple (run seed, generation, individual id, purpose), never from
/// time or thread order, so a run repeats exactly on any machine and any number of threads.
#include <cmath>
#include <cstdint>
#include <random>

namespace softgait::evolve {

/// SplitMix64 finaliser: a well-mixed 64-bit value of x.
inline std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

/// What a stream is drawn for (part of its seed, so streams of one individual differ).
enum class RngPurpose : std::uint64_t { Initial = 1, Breed = 2, FixedGait = 3, EvalCommand = 4 };

/// A random stream for one purpose of one individual of one generation of one run.
class Rng {
 public:
  Rng(std::uint64_t seed, std::uint64_t generation, std::uint64_t id, RngPurpose purpose)
      : m_engine(splitmix64(splitmix64(splitmix64(splitmix64(seed) ^ generation) ^ id) ^
                            static_cast<std::uint64_t>(purpose))) {}
  /// Uniform in [0, 1) with 53 random bits.
  double uniform() { return static_cast<double>(m_engine() >> 11) * 0x1.0p-53; }
  /// Uniform in [lo, hi).
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [0, n), n > 0 (rejection sampling: no modulo bias).
  std::uint64_t index(std::uint64_t n) {
    const std::uint64_t limit = ~std::uint64_t{0} - (~std::uint64_t{0} % n);
    std::uint64_t x;
    do x = m_engine(); while (x >= limit);
    return x % n;
  }
  /// Standard normal (Box-Muller, one of the pair).
  double normal() {
    const double u1 = 1.0 - uniform();  // (0, 1]
    const double u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(6.283185307179586 * u2);
  }

 private:
  std::mt19937_64 m_engine;
};

}  // namespace softgait::evolve
