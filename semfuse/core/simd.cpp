#include "semfuse/core/simd.hpp"

#include <atomic>
#include <cstdlib>
#include <stdexcept>

#include "semfuse/core/logging.hpp"

namespace semfuse::core {

namespace {

SimdLevel initialLevel() {
  const SimdLevel best = bestSimdLevel();
  const char* env = std::getenv("SEMFUSE_SIMD");
  if (!env || !*env) return best;
  try {
    const SimdLevel wanted = parseSimdLevel(env);
    if (wanted <= best) return wanted;
    logWarn(std::string("SEMFUSE_SIMD=") + env + ": this CPU lacks it; using " + simdLevelName(best));
  } catch (const std::invalid_argument& e) {
    logWarn(std::string("SEMFUSE_SIMD: ") + e.what() + "; using " + simdLevelName(best));
  }
  return best;
}

std::atomic<SimdLevel>& level() {
  static std::atomic<SimdLevel> l{initialLevel()};
  return l;
}

}  // namespace

SimdLevel bestSimdLevel() {
#if SEMFUSE_HAVE_AVX2_KERNELS
  static const bool avx2 = __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma");
  static const bool avx512 = avx2 && __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512vl") &&
                             __builtin_cpu_supports("avx512bw") && __builtin_cpu_supports("avx512dq");
  if (avx512) return SimdLevel::kAvx512;
  if (avx2) return SimdLevel::kAvx2;
#endif
  return SimdLevel::kBaseline;
}

SimdLevel simdLevel() { return level().load(std::memory_order_relaxed); }

void setSimdLevel(SimdLevel l) {
  if (l > bestSimdLevel()) {
    throw std::invalid_argument(std::string("setSimdLevel: this CPU or build lacks ") + simdLevelName(l));
  }
  level().store(l, std::memory_order_relaxed);
}

const char* simdLevelName(SimdLevel l) {
  switch (l) {
    case SimdLevel::kBaseline: return "baseline";
    case SimdLevel::kAvx2: return "avx2";
    case SimdLevel::kAvx512: return "avx512";
  }
  return "?";
}

SimdLevel parseSimdLevel(const std::string& name) {
  for (const SimdLevel l : {SimdLevel::kBaseline, SimdLevel::kAvx2, SimdLevel::kAvx512}) {
    if (name == simdLevelName(l)) return l;
  }
  throw std::invalid_argument("SIMD level '" + name + "' is not one of baseline, avx2, avx512");
}

}  // namespace semfuse::core
