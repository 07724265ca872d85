#pragma once
/// Run-time choice of the vector instruction set for the hot kernels (fusion, projection).
/// A Debian package is built for the portable x86-64 baseline (SSE2), but the robot's CPU
/// usually has AVX2 (the paper's i7-8559U does): the kernels are compiled twice, for the
/// baseline with 4-lane vectors and with SEMFUSE_TARGET_AVX2 with 8-lane ones, and the
/// dispatcher picks the best the CPU has. ESPNetv2's convolution tiles and up-scaled pyramid
/// stages are compiled a third time with SEMFUSE_TARGET_AVX512 (16-lane vectors); at that
/// level every other kernel runs its AVX2 form. All give the same results up to float rounding.
///
/// SEMFUSE_SIMD=baseline (or avx2, avx512) in the environment overrides the choice, as does
/// setSimdLevel(): benchmarks compare the levels in one run, tests check they agree.

#include <string>

#if (defined(__x86_64__) || defined(__i386__)) && defined(__GNUC__)
#define SEMFUSE_HAVE_AVX2_KERNELS 1
#define SEMFUSE_TARGET_AVX2 __attribute__((target("avx2,fma")))
#define SEMFUSE_TARGET_AVX512 __attribute__((target("avx512f,avx512vl,avx512bw,avx512dq,avx2,fma")))
#else
#define SEMFUSE_HAVE_AVX2_KERNELS 0
#endif

namespace semfuse::core {

enum class SimdLevel {
  kBaseline,  ///< 4-lane vectors: SSE2 on x86-64, NEON on aarch64
  kAvx2,      ///< 8-lane vectors: AVX2 and FMA (x86-64 only)
  kAvx512,    ///< AVX-512 (F, VL, BW, DQ): 16-lane vectors where a kernel has them (ESPNetv2's convolutions), AVX2's elsewhere
};

/// The level the kernels run at now.
SimdLevel simdLevel();
/// The best level this CPU supports.
SimdLevel bestSimdLevel();
/// Sets the level for the whole process; throws std::invalid_argument when the CPU (or
/// this build) lacks it.
void setSimdLevel(SimdLevel level);
/// "baseline", "avx2", "avx512"; parseSimdLevel throws std::invalid_argument listing the choices.
const char* simdLevelName(SimdLevel level);
SimdLevel parseSimdLevel(const std::string& name);

/// The kernels for a distribution of `classes` floats (core::ClassChunks<W, K>): 8 lanes
/// for 8..32 classes at the AVX2 level, 4 lanes for 4..32 classes, the plain loop (W = 1)
/// otherwise. Maker::baseline<W, K>() and (where AVX2 kernels are built) Maker::avx2<W, K>()
/// return the Maker::Kernels compiled for those sizes.
template <class Maker>
typename Maker::Kernels pickChunkKernels(int classes) {
#if SEMFUSE_HAVE_AVX2_KERNELS
  if (simdLevel() >= SimdLevel::kAvx2 && classes >= 8) {
    switch ((classes + 7) / 8) {
      case 1: return Maker::template avx2<8, 1>();
      case 2: return Maker::template avx2<8, 2>();
      case 3: return Maker::template avx2<8, 3>();
      case 4: return Maker::template avx2<8, 4>();
      default: break;
    }
  }
#endif
  if (classes >= 4) {
    switch ((classes + 3) / 4) {
      case 1: return Maker::template baseline<4, 1>();
      case 2: return Maker::template baseline<4, 2>();
      case 3: return Maker::template baseline<4, 3>();
      case 4: return Maker::template baseline<4, 4>();
      case 5: return Maker::template baseline<4, 5>();
      case 6: return Maker::template baseline<4, 6>();
      case 7: return Maker::template baseline<4, 7>();
      case 8: return Maker::template baseline<4, 8>();
      default: break;
    }
  }
  return Maker::template baseline<1, 0>();
}

}  // namespace semfuse::core
