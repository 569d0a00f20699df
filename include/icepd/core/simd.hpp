// The bond kernels' one switch between their AVX-512 and scalar forms (KernelPath), and the
// AVX-512 helpers the vector kernels (PMB, LPS, correspondence) share. The vector forms are
// compiled where the target has AVX-512F/BW/VL (ICEPD_SIMD_AVX512); every kernel keeps its
// scalar form for other machines and for KernelPath::Scalar.
#pragma once

#include <cstdint>
#include <cstdlib>
#include <string_view>

#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__)
#define ICEPD_SIMD_AVX512 1
#endif

namespace icepd {

// Which form of its bond kernels a term runs. Auto: the AVX-512 form where the build has it and
// the term's data allow it (e.g. LPS needs classed lengths); Scalar: the scalar form always.
enum class KernelPath { Auto, Scalar };

// The process-wide setting, read by PmbTerm, LpsTerm and CorrespondenceTerm when constructed:
// Auto, or Scalar when the environment has ICEPD_KERNELS=scalar (compare the two forms of one
// binary with tools/icepd-compare-builds). Tests change it with ScopedKernelPath.
inline KernelPath& kernel_path_setting() {
  static KernelPath path = [] {
    const char* env = std::getenv("ICEPD_KERNELS");
    return env && std::string_view(env) == "scalar" ? KernelPath::Scalar : KernelPath::Auto;
  }();
  return path;
}
inline KernelPath kernel_path() {
  return kernel_path_setting();
}

// True when a term constructed now may run vector kernels.
inline bool vector_kernels_allowed() {
#if defined(ICEPD_SIMD_AVX512)
  return kernel_path() == KernelPath::Auto;
#else
  return false;
#endif
}

// Sets the path for the terms constructed during its life (tests: both forms side by side).
class ScopedKernelPath {
public:
  explicit ScopedKernelPath(KernelPath path) : previous_(kernel_path()) {
    kernel_path_setting() = path;
  }
  ~ScopedKernelPath() { kernel_path_setting() = previous_; }
  ScopedKernelPath(const ScopedKernelPath&) = delete;
  ScopedKernelPath& operator=(const ScopedKernelPath&) = delete;

private:
  KernelPath previous_;
};

} // namespace icepd

#if defined(ICEPD_SIMD_AVX512)
// GCC 12 flags the deliberately undefined vectors inside its own AVX-512 intrinsics
// (_mm512_undefined_pd, GCC PR 105593) wherever they are inlined: a false positive. The state
// at the intrinsics' own lines decides, so it is set around their first inclusion only.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wuninitialized"
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <immintrin.h>
#pragma GCC diagnostic pop

namespace icepd::simd {

// Four doubles per point, one vector per slot: lane k holds point j[k]'s value.
struct Rows4 {
  __m512d x, y, z, w;
};

// Loads the first four doubles of the rows of the 8 points j[0..7] (rows `stride` doubles
// apart, 32-byte aligned) and transposes them: two 256-bit loads per vector, then unpack and
// permute, which beats eight-way gathers on the lattices' neighbour lists.
inline Rows4 load_rows4(const double* base, long stride, const std::int32_t* j) {
  const __m512i pick_x = _mm512_setr_epi64(0, 4, 1, 5, 8, 12, 9, 13),
                pick_z = _mm512_setr_epi64(2, 6, 3, 7, 10, 14, 11, 15);
  const auto pair = [&](int k) {
    return _mm512_insertf64x4(_mm512_castpd256_pd512(_mm256_load_pd(base + stride * j[k])),
                              _mm256_load_pd(base + stride * j[k + 1]), 1);
  };
  const __m512d p01 = pair(0), p23 = pair(2), p45 = pair(4), p67 = pair(6);
  // lo = [x0 x2 z0 z2 x1 x3 z1 z3] (and 4..7), hi = the same with y and the 4th slot.
  const __m512d lo_a = _mm512_unpacklo_pd(p01, p23), hi_a = _mm512_unpackhi_pd(p01, p23);
  const __m512d lo_b = _mm512_unpacklo_pd(p45, p67), hi_b = _mm512_unpackhi_pd(p45, p67);
  return {_mm512_permutex2var_pd(lo_a, pick_x, lo_b), _mm512_permutex2var_pd(hi_a, pick_x, hi_b),
          _mm512_permutex2var_pd(lo_a, pick_z, lo_b), _mm512_permutex2var_pd(hi_a, pick_z, hi_b)};
}

} // namespace icepd::simd
#endif
