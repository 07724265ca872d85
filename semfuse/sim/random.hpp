#pragma once
/// Portable, seeded randomness: the same seed gives the same world and the same sensor
/// noise on every machine (std:: distributions differ between standard libraries).

#include <cmath>
#include <cstdint>
#include <random>

#include "semfuse/core/hash.hpp"

namespace semfuse::sim {

class Rng {
 public:
  explicit Rng(std::uint64_t seed) : engine_(seed) {}
  /// Uniform in [0, 1).
  double uniform() { return static_cast<double>(engine_() >> 11) * 0x1.0p-53; }
  double uniform(double lo, double hi) { return lo + (hi - lo) * uniform(); }
  /// Uniform integer in [lo, hi].
  int integer(int lo, int hi) { return lo + static_cast<int>(uniform() * (hi - lo + 1)); }
  bool chance(double p) { return uniform() < p; }
  /// Standard normal (Box-Muller).
  double normal() {
    const double u1 = 1.0 - uniform(), u2 = uniform();
    return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * M_PI * u2);
  }
  double normal(double mean, double sigma) { return mean + sigma * normal(); }
  std::uint64_t next() { return engine_(); }

 private:
  std::mt19937_64 engine_;
};

using core::mix64;

/// A seed for stream `stream` of item `index` under a base seed.
inline std::uint64_t deriveSeed(std::uint64_t seed, std::uint64_t stream, std::uint64_t index) {
  return mix64(seed ^ mix64(stream * 0x100000001b3ull ^ mix64(index)));
}

/// Deterministic per-index noise: the same (seed, index) gives the same value in any thread.
/// Uniform in [0, 1).
inline double hashUniform(std::uint64_t seed, std::uint64_t index) {
  return static_cast<double>(mix64(seed ^ mix64(index)) >> 11) * 0x1.0p-53;
}
/// About standard normal: Irwin-Hall, the sum of four 16-bit uniforms of one hash scaled to
/// unit variance. Close to normal (tails end at 3.5 sigma) and a fifth of the cost of
/// Box-Muller per pixel.
inline double hashNormal(std::uint64_t seed, std::uint64_t index) {
  const std::uint64_t h = mix64(seed ^ mix64(index ^ 0x632be59bd9b4e019ull));
  const double sum = static_cast<double>((h & 0xffff) + ((h >> 16) & 0xffff) + ((h >> 32) & 0xffff) + (h >> 48));
  return (sum / 65535.0 - 2.0) * 1.7320508075688772;
}

/// Smooth value noise in [-1, 1] on a unit lattice (trilinear over hashed corners).
float valueNoise(float x, float y, float z, std::uint64_t seed);
/// The same in two dimensions (bilinear over four hashed corners).
float valueNoise2(float x, float y, std::uint64_t seed);

}  // namespace semfuse::sim
