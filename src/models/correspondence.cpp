#include "icepd/models/correspondence.hpp"

#include "icepd/core/petsc_check.hpp"
#include "icepd/core/rank_values.hpp"
#include "icepd/core/simd.hpp"
#include "icepd/models/influence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#if defined(__AVX512F__) && defined(__AVX512BW__) && defined(__AVX512VL__)
#include <immintrin.h>
#define ICEPD_CORR_AVX512 1
// GCC 12 warns about the deliberately undefined vectors inside its own AVX-512 intrinsics
// (_mm512_undefined_pd, GCC PR 105593) wherever they are inlined: a false positive.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <limits>
#include <numbers>
#include <sstream>
#include <stdexcept>

namespace icepd {

namespace {

// 3x3 row-major helpers, by hand: the compiler keeps them in registers.
inline void mat_mul(const double* a, const double* b, double* c) {
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      c[3 * r + k] = a[3 * r] * b[k] + a[3 * r + 1] * b[3 + k] + a[3 * r + 2] * b[6 + k];
}

inline double norm1(const double* a) {
  double best = 0.0;
  for (int k = 0; k < 3; ++k)
    best = std::max(best, std::abs(a[k]) + std::abs(a[3 + k]) + std::abs(a[6 + k]));
  return best;
}

// Inverse of a 3x3 matrix and its reciprocal 1-norm condition number (0 when singular).
inline double invert(const double* a, double* inv) {
  const double c00 = a[4] * a[8] - a[5] * a[7], c01 = a[5] * a[6] - a[3] * a[8],
               c02 = a[3] * a[7] - a[4] * a[6];
  const double det = a[0] * c00 + a[1] * c01 + a[2] * c02;
  const double scale = norm1(a);
  if (!(std::abs(det) > 0.0) || !(scale > 0.0) || !std::isfinite(det)) return 0.0;
  const double r = 1.0 / det;
  inv[0] = c00 * r;
  inv[1] = (a[2] * a[7] - a[1] * a[8]) * r;
  inv[2] = (a[1] * a[5] - a[2] * a[4]) * r;
  inv[3] = c01 * r;
  inv[4] = (a[0] * a[8] - a[2] * a[6]) * r;
  inv[5] = (a[2] * a[3] - a[0] * a[5]) * r;
  inv[6] = c02 * r;
  inv[7] = (a[1] * a[6] - a[0] * a[7]) * r;
  inv[8] = (a[0] * a[4] - a[1] * a[3]) * r;
  return 1.0 / (scale * norm1(inv));
}

// Largest eigenvalue of a symmetric 3x3 matrix (closed form, Smith 1961).
double max_symmetric_eigenvalue(const double* a) {
  const double p1 = a[1] * a[1] + a[2] * a[2] + a[5] * a[5];
  const double q = (a[0] + a[4] + a[8]) / 3.0;
  if (p1 == 0.0) return std::max({a[0], a[4], a[8]});
  const double p2 =
      (a[0] - q) * (a[0] - q) + (a[4] - q) * (a[4] - q) + (a[8] - q) * (a[8] - q) + 2.0 * p1;
  const double p = std::sqrt(p2 / 6.0);
  double b[9];
  for (int k = 0; k < 9; ++k) b[k] = (a[k] - (k % 4 == 0 ? q : 0.0)) / p;
  const double det_b = b[0] * (b[4] * b[8] - b[5] * b[7]) - b[1] * (b[3] * b[8] - b[5] * b[6]) +
                       b[2] * (b[3] * b[7] - b[4] * b[6]);
  const double r = std::clamp(det_b / 2.0, -1.0, 1.0);
  return q + 2.0 * p * std::cos(std::acos(r) / 3.0);
}

// Green strain E = (H + H^T + H^T H) / 2 from H = F - I, stored xx yy zz yz xz xy.
inline void green_from_gradient(const double* h, double* e) {
  const auto hth = [h](int a, int b) {
    return h[a] * h[b] + h[3 + a] * h[3 + b] + h[6 + a] * h[6 + b];
  };
  e[0] = h[0] + 0.5 * hth(0, 0);
  e[1] = h[4] + 0.5 * hth(1, 1);
  e[2] = h[8] + 0.5 * hth(2, 2);
  e[3] = 0.5 * (h[5] + h[7] + hth(1, 2));
  e[4] = 0.5 * (h[2] + h[6] + hth(0, 2));
  e[5] = 0.5 * (h[1] + h[3] + hth(0, 1));
}

// Isotropic C:E as a full symmetric 3x3 (row-major).
inline void hooke(const double* e, double lambda, double mu, double* s) {
  const double tr = lambda * (e[0] + e[1] + e[2]);
  s[0] = tr + 2.0 * mu * e[0];
  s[4] = tr + 2.0 * mu * e[1];
  s[8] = tr + 2.0 * mu * e[2];
  s[5] = s[7] = 2.0 * mu * e[3];
  s[2] = s[6] = 2.0 * mu * e[4];
  s[1] = s[3] = 2.0 * mu * e[5];
}

// Silling 2017's exchange block per point, laid out for the force kernel's 512-bit rows (A =
// retention x P K^-1, k = retention x stabilisation scale, kH = k H):
//   [0..7]   A00 A01 A02 k   | A10 A11 A12 0
//   [8..15]  kH00 kH01 kH02 0 | kH10 kH11 kH12 0
//   [16..23] A20 A21 A22 0   | kH20 kH21 kH22 0
// so a row times (xi, 0, xi, 0) gives the matrix rows' products with no transpose (k meets the
// 0 of the padded x rows).
constexpr int silling_block = 24;
constexpr int silling_a[9] = {0, 1, 2, 4, 5, 6, 16, 17, 18};
constexpr int silling_kh[9] = {8, 9, 10, 12, 13, 14, 20, 21, 22};
constexpr int silling_k = 3;

int block_size_of(StabilizationKind kind) {
  switch (kind) {
  case StabilizationKind::None:
    return 9; // A
  case StabilizationKind::Littlewood:
    return 19; // A, H, bond stiffness scale
  case StabilizationKind::Silling2017:
    return silling_block; // A, k H, k in the force kernel's padded rows
  case StabilizationKind::Wan2019:
    return 24; // A, H, C:K^-1 (symmetric, 6)
  }
  return 9;
}

const char* stabilization_name(StabilizationKind kind) {
  switch (kind) {
  case StabilizationKind::None:
    return "none";
  case StabilizationKind::Littlewood:
    return "littlewood";
  case StabilizationKind::Silling2017:
    return "silling2017";
  case StabilizationKind::Wan2019:
    return "wan2019";
  }
  return "none";
}

#if defined(ICEPD_CORR_AVX512)
// Bonds b .. b+7 of a family: live lanes (inside the family) and their neighbour indices (lanes
// past the end read point 0: a valid address, masked off).
struct Lanes {
  __mmask8 live;
  const std::int32_t* j;
};
inline Lanes lanes_of(long b, long end, const std::int32_t* neighbor, std::int32_t* tail) {
  const long left = end - b;
  if (left >= 8) return {__mmask8(0xff), neighbor + b};
  const __mmask8 live = __mmask8((1u << left) - 1u);
  _mm256_store_si256(reinterpret_cast<__m256i*>(tail),
                     _mm256_maskz_loadu_epi32(live, neighbor + b));
  return {live, tail};
}

// |xi| of bonds b .. b+7 (lanes in m; the others `one`): through Domain's 1-byte classes (padded
// by 8, but masked anyway) into its table, or from its per-bond array when unclassed. The
// weights w V_n (per class or per bond) are read the same way.
inline __m512d load_lengths(const Domain::BondLengths& lengths, long b, __mmask8 m, __m512d one) {
  if (lengths.length_class)
    return _mm512_mask_i32gather_pd(
        one, m, _mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8(m, lengths.length_class + b)),
        lengths.table, 8);
  return _mm512_mask_loadu_pd(one, m, lengths.table + b);
}

inline __mmask8 intact_mask(const std::uint8_t* intact, long b, __mmask8 live) {
  const __m128i flags = _mm_maskz_loadu_epi8(live, intact + b);
  return __mmask8(_mm_test_epi8_mask(flags, flags) & live);
}

// Rows r[0..7] of 8 doubles -> columns c[k] = (r[0][k], ..., r[7][k]) for the k in want.
template <int Want> inline void transpose8(const __m512d* r, __m512d* c) {
  const __m512d t0 = _mm512_unpacklo_pd(r[0], r[1]), t1 = _mm512_unpackhi_pd(r[0], r[1]);
  const __m512d t2 = _mm512_unpacklo_pd(r[2], r[3]), t3 = _mm512_unpackhi_pd(r[2], r[3]);
  const __m512d t4 = _mm512_unpacklo_pd(r[4], r[5]), t5 = _mm512_unpackhi_pd(r[4], r[5]);
  const __m512d t6 = _mm512_unpacklo_pd(r[6], r[7]), t7 = _mm512_unpackhi_pd(r[6], r[7]);
  // t0 = (r0.0 r1.0 r0.2 r1.2 r0.4 r1.4 r0.6 r1.6), t1 the same with .1 .3 .5 .7.
  const __m512i lo = _mm512_setr_epi64(0, 1, 8, 9, 4, 5, 12, 13),
                hi = _mm512_setr_epi64(2, 3, 10, 11, 6, 7, 14, 15);
  // s_even_a = (c0 of r0..r3, c4 of r0..r3), s_even_b = (c2.., c6..), odd: c1/c5, c3/c7.
  const __m512d a0 = _mm512_permutex2var_pd(t0, lo, t2), b0 = _mm512_permutex2var_pd(t4, lo, t6);
  const __m512d a2 = _mm512_permutex2var_pd(t0, hi, t2), b2 = _mm512_permutex2var_pd(t4, hi, t6);
  const __m512d a1 = _mm512_permutex2var_pd(t1, lo, t3), b1 = _mm512_permutex2var_pd(t5, lo, t7);
  const __m512d a3 = _mm512_permutex2var_pd(t1, hi, t3), b3 = _mm512_permutex2var_pd(t5, hi, t7);
  if constexpr (Want & 1) c[0] = _mm512_shuffle_f64x2(a0, b0, 0x44);
  if constexpr (Want & 2) c[1] = _mm512_shuffle_f64x2(a1, b1, 0x44);
  if constexpr (Want & 4) c[2] = _mm512_shuffle_f64x2(a2, b2, 0x44);
  if constexpr (Want & 8) c[3] = _mm512_shuffle_f64x2(a3, b3, 0x44);
  if constexpr (Want & 16) c[4] = _mm512_shuffle_f64x2(a0, b0, 0xee);
  if constexpr (Want & 32) c[5] = _mm512_shuffle_f64x2(a1, b1, 0xee);
  if constexpr (Want & 64) c[6] = _mm512_shuffle_f64x2(a2, b2, 0xee);
  if constexpr (Want & 128) c[7] = _mm512_shuffle_f64x2(a3, b3, 0xee);
}
#endif
} // namespace

CorrespondenceTerm::CorrespondenceTerm(const Scene& scene, Domain& domain, std::size_t material)
    : d_(domain), material_name_(scene.materials[material].name),
      rows_(owned_points_of_material(scene, domain, material)) {
  const Material& mat = scene.materials[material];
  density_ = mat.density;
  mu_ = mat.shear_modulus();
  bulk_ = mat.bulk_modulus();
  lambda_ = bulk_ - 2.0 * mu_ / 3.0;
  delta_ = scene.horizon();
  bond_constant_ = 18.0 * bulk_ / (std::numbers::pi * delta_ * delta_ * delta_ * delta_);
  stress_ = mat.stress;
  influence_ = mat.influence;
  failure_ = mat.failure.kind;
  critical_stretch_ = mat.failure.critical_stretch;
  critical_equivalent_strain_ = mat.failure.critical_equivalent_strain;
  stab_ = mat.stabilization.kind;
  stab_coefficient_ = mat.stabilization.coefficient;
  if (stab_ != StabilizationKind::None && !(stab_coefficient_ > 0.0))
    stab_ = StabilizationKind::None; // coefficient 0 is "off": compile the pass away
  block_size_ = block_size_of(stab_);

  // w V_n per length class if every bond of the rows gives its class's double (checked bond by
  // bond, so the table holds exactly the per-bond products); else one double per bond.
  const auto bond_product = [&](long b) {
    return influence(influence_, d_.bond_length(b), delta_) * d_.volume[d_.bond_neighbor[b]];
  };
  if (d_.bond_lengths_classed()) {
    std::vector<double> table(d_.length_table.size(), 0.0);
    std::vector<std::uint8_t> seen(d_.length_table.size(), 0);
    bool classed = true;
    for (std::int32_t i : rows_)
      for (long b = d_.bond_offset[i]; classed && b < d_.bond_offset[i + 1]; ++b) {
        const std::uint8_t c = d_.bond_length_class[static_cast<std::size_t>(b)];
        const double w = bond_product(b);
        if (!seen[c]) {
          seen[c] = 1;
          table[c] = w;
        } else if (!(table[c] == w)) {
          classed = false;
        }
      }
    if (classed) weight_class_ = std::move(table);
  }
  if (weight_class_.empty()) {
    weight_.assign(static_cast<std::size_t>(d_.n_bonds()), 0.0);
    for (std::int32_t i : rows_)
      for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) weight_[b] = bond_product(b);
  }
  {
    bool uniform = true;
    double first = -1.0;
    for (std::int32_t i : rows_)
      for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
        const double w = bond_weight(b);
        if (first < 0.0) first = w;
        uniform = uniform && w == first;
      }
    if (uniform && first > 0.0) uniform_weight_ = first;
  }
  if (stab_ == StabilizationKind::Silling2017 && !weight_class_.empty())
    for (std::size_t c = 0; c < weight_class_.size(); ++c)
      spring_table_.push_back(weight_class_[c] / d_.length_table[c]);
  {
    const long nl = d_.n_local();
    xu_storage_.assign(static_cast<std::size_t>(8 * nl + 8), 0.0);
    const auto misalign = reinterpret_cast<std::uintptr_t>(xu_storage_.data()) % 64;
    xu_ = xu_storage_.data() + (misalign ? (64 - misalign) / sizeof(double) : 0);
    for (long k = 0; k < nl; ++k)
      for (int a = 0; a < 3; ++a) xu_[8 * k + a] = d_.x[3 * k + a];
  }
  const std::size_t n = static_cast<std::size_t>(d_.n_owned);
  kinv_.assign(9 * n, 0.0);
  grad_.assign(9 * n, 0.0);
  strain_.assign(6 * n, 0.0);
  stab_scale_.assign(n, 0.0);
  unsupported_.assign(n, 0);
  lost_bond_.assign(n, 0);
  retention_.assign(n, 1.0);
  lost_rows_.reserve(rows_.size());
  for (std::int32_t i : rows_) compute_shape_tensor(i);

  // GhostField rows are 64-byte aligned: the Silling 2017 kernel's 192-byte rows would straddle
  // two cache lines on every load from PETSc's own array (16 bytes past a boundary, measured).
  block_field_ = std::make_unique<GhostField>(d_, block_size_);
  if (failure_ == FailureKind::EquivalentStrain) {
    strain_field_ = std::make_unique<GhostField>(d_, 6);
    build_screening_grid();
  }
}

// Cells of side h >= every bond of the rows (x (1 + 1e-9): cell indices of a bond's ends then
// differ by at most 1 per axis). Checked on every bond: any bond that spans more (or too many
// cells for the points) switches screening off, so the skip never rests on an unchecked claim.
void CorrespondenceTerm::build_screening_grid() {
  const long nl = d_.n_local();
  double longest = 0.0;
  for (std::int32_t i : rows_)
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b)
      longest = std::max(longest, d_.bond_length(b));
  if (nl == 0 || !(longest > 0.0)) return;
  const double h = longest * (1.0 + 1e-9);
  double lo[3], hi[3];
  for (int a = 0; a < 3; ++a) lo[a] = hi[a] = d_.x[static_cast<std::size_t>(a)];
  for (long k = 0; k < nl; ++k)
    for (int a = 0; a < 3; ++a) {
      lo[a] = std::min(lo[a], d_.x[3 * k + a]);
      hi[a] = std::max(hi[a], d_.x[3 * k + a]);
    }
  double total = 1.0;
  for (int a = 0; a < 3; ++a) {
    const double span = std::floor((hi[a] - lo[a]) / h) + 1.0;
    total *= span;
    cells_[a] = span < 1e9 ? static_cast<int>(span) : 0;
  }
  if (!(total <= 4.0 * static_cast<double>(nl) + 1024.0)) return; // sparse points: no grid
  std::vector<std::int32_t> cell_of(static_cast<std::size_t>(nl));
  std::vector<int> coord(static_cast<std::size_t>(3 * nl));
  for (long k = 0; k < nl; ++k) {
    for (int a = 0; a < 3; ++a)
      coord[3 * k + a] = std::min(cells_[a] - 1, static_cast<int>((d_.x[3 * k + a] - lo[a]) / h));
    cell_of[k] = (coord[3 * k + 2] * cells_[1] + coord[3 * k + 1]) * cells_[0] + coord[3 * k];
  }
  for (std::int32_t i : rows_)
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      const std::int32_t j = d_.bond_neighbor[b];
      for (int a = 0; a < 3; ++a)
        if (std::abs(coord[3 * i + a] - coord[3 * j + a]) > 1) return;
    }
  cell_of_ = std::move(cell_of);
  point_bound_.assign(static_cast<std::size_t>(nl), 0.0);
  cell_max_.assign(static_cast<std::size_t>(total), 0.0);
  around_max_.assign(static_cast<std::size_t>(total), 0.0);
}

CorrespondenceTerm::~CorrespondenceTerm() = default;

std::string CorrespondenceTerm::describe() const {
  std::ostringstream o;
  o << "correspondence (non-ordinary state-based) on material '" << material_name_
    << "': F from K^-1 (Eqs. 11-12), Green strain, "
    << (stress_ == StressMeasure::Paper ? "P = J (C:E) F^-T (Eq. 5)"
                                        : "St. Venant-Kirchhoff P = F S");
  if (failure_ == FailureKind::EquivalentStrain)
    o << ", equivalent-strain failure E_cr = " << critical_equivalent_strain_;
  else if (failure_ == FailureKind::CriticalStretch)
    o << ", critical stretch " << critical_stretch_;
  if (stab_ != StabilizationKind::None)
    o << ", " << stabilization_name(stab_) << " stabilisation G = " << stab_coefficient_;
  o << "; ghost exchanges per step: u, "
    << (failure_ == FailureKind::EquivalentStrain ? "E (6), " : "") << "A";
  if (stab_ != StabilizationKind::None) o << "+stabilisation";
  o << " (" << block_size_ << ")";
  return o.str();
}

// Energy the point's own force state stores, before the retention factor: W_i V_i (W = 1/2
// E:C:E) plus the stabilisation springs of its intact bonds, V_i sum_n 1/2 k_i (w/|xi|) |z_in|^2
// (Littlewood: the part along the deformed bond; Wan: 1/2 w z.(G C:K^-1).z). Zero if unsupported.
double CorrespondenceTerm::point_energy(std::int32_t i, const double* u) const {
  if (unsupported_[i]) return 0.0;
  const double* e = &strain_[6 * static_cast<std::size_t>(i)];
  const double tr = e[0] + e[1] + e[2];
  const double ee =
      e[0] * e[0] + e[1] * e[1] + e[2] * e[2] + 2.0 * (e[3] * e[3] + e[4] * e[4] + e[5] * e[5]);
  double springs = 0.0;
#if defined(ICEPD_CORR_AVX512)
  // Silling 2017 with u in the kernel rows: 8 bonds per vector (lanes as in deformation_pass,
  // so the sum depends only on the family), sum c |z_in|^2 times 1/2 k_i once per point.
  if (stab_ == StabilizationKind::Silling2017 && u == xu_source_) {
    const double* h = &grad_[9 * static_cast<std::size_t>(i)];
    const double* xu = xu_;
    const double* pi = xu + 8 * static_cast<long>(i);
    const Domain::BondLengths lens = d_.bond_lengths();
    const Domain::BondLengths wts =
        weight_class_.empty()
            ? Domain::BondLengths{nullptr, weight_.data()}
            : Domain::BondLengths{d_.bond_length_class.data(), weight_class_.data()};
    const bool table = !spring_table_.empty();
    const __m512d zero = _mm512_setzero_pd(), one = _mm512_set1_pd(1.0);
    __m512d hm[9];
    for (int k = 0; k < 9; ++k) hm[k] = _mm512_set1_pd(h[k]);
    __m512d acc = zero;
    alignas(32) std::int32_t tail[8];
    const long end = d_.bond_offset[i + 1];
    for (long b = d_.bond_offset[i]; b < end; b += 8) {
      const Lanes lanes = lanes_of(b, end, d_.bond_neighbor.data(), tail);
      const __mmask8 m = intact_mask(d_.bond_intact.data(), b, lanes.live);
      if (!m) continue;
      __m512d row[8], col[8];
      for (int k = 0; k < 8; ++k) row[k] = _mm512_load_pd(xu + 8 * static_cast<long>(lanes.j[k]));
      transpose8<0x77>(row, col);
      const __m512d s0 = _mm512_sub_pd(col[0], _mm512_set1_pd(pi[0])),
                    s1 = _mm512_sub_pd(col[1], _mm512_set1_pd(pi[1])),
                    s2 = _mm512_sub_pd(col[2], _mm512_set1_pd(pi[2]));
      __m512d zz = zero;
      for (int r = 0; r < 3; ++r) {
        const __m512d hs = _mm512_fmadd_pd(
            hm[3 * r + 2], s2, _mm512_fmadd_pd(hm[3 * r + 1], s1, _mm512_mul_pd(hm[3 * r], s0)));
        const __m512d z = _mm512_sub_pd(_mm512_sub_pd(col[4 + r], _mm512_set1_pd(pi[4 + r])), hs);
        zz = _mm512_fmadd_pd(z, z, zz);
      }
      const __m512d c =
          table ? _mm512_mask_i32gather_pd(
                      one, m, _mm256_cvtepu8_epi32(_mm_maskz_loadu_epi8(m, lens.length_class + b)),
                      spring_table_.data(), 8)
                : _mm512_div_pd(load_lengths(wts, b, m, zero), load_lengths(lens, b, m, one));
      acc = _mm512_mask3_fmadd_pd(c, zz, acc, m);
    }
    springs = 0.5 * stab_scale_[i] * _mm512_reduce_add_pd(acc);
    return (0.5 * lambda_ * tr * tr + mu_ * ee + springs) * d_.volume[i];
  }
#endif
  if (stab_ != StabilizationKind::None) {
    const double* h = &grad_[9 * static_cast<std::size_t>(i)];
    const double* kinv = &kinv_[9 * static_cast<std::size_t>(i)];
    const double* x = d_.x.data();
    const double g = stab_coefficient_, ltr = lambda_ * (kinv[0] + kinv[4] + kinv[8]);
    const double c[6] = {g * (ltr + 2.0 * mu_ * kinv[0]), g * (ltr + 2.0 * mu_ * kinv[4]),
                         g * (ltr + 2.0 * mu_ * kinv[8]), g * 2.0 * mu_ * kinv[5],
                         g * 2.0 * mu_ * kinv[2],         g * 2.0 * mu_ * kinv[1]};
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      if (!d_.bond_intact[b]) continue;
      const std::int32_t j = d_.bond_neighbor[b];
      double s[3], z[3];
      for (int k = 0; k < 3; ++k) s[k] = x[3 * j + k] - x[3 * i + k];
      for (int k = 0; k < 3; ++k)
        z[k] = u[3 * j + k] - u[3 * i + k] -
               (h[3 * k] * s[0] + h[3 * k + 1] * s[1] + h[3 * k + 2] * s[2]);
      const double w = bond_weight(b);
      if (stab_ == StabilizationKind::Silling2017) {
        springs += 0.5 * stab_scale_[i] * w / d_.bond_length(b) *
                   (z[0] * z[0] + z[1] * z[1] + z[2] * z[2]);
      } else if (stab_ == StabilizationKind::Littlewood) {
        const double y[3] = {s[0] + u[3 * j] - u[3 * i], s[1] + u[3 * j + 1] - u[3 * i + 1],
                             s[2] + u[3 * j + 2] - u[3 * i + 2]};
        const double yy = y[0] * y[0] + y[1] * y[1] + y[2] * y[2];
        const double zy = z[0] * y[0] + z[1] * y[1] + z[2] * y[2];
        if (yy > 0.0) springs += 0.5 * stab_scale_[i] * w / d_.bond_length(b) * zy * zy / yy;
      } else if (stab_ == StabilizationKind::Wan2019) {
        springs += 0.5 * w *
                   (c[0] * z[0] * z[0] + c[1] * z[1] * z[1] + c[2] * z[2] * z[2] +
                    2.0 * (c[3] * z[1] * z[2] + c[4] * z[0] * z[2] + c[5] * z[0] * z[1]));
      }
    }
  }
  return (0.5 * lambda_ * tr * tr + mu_ * ee + springs) * d_.volume[i];
}

// A point whose retention reached zero: no stress, no stabilisation, for good.
void CorrespondenceTerm::make_unsupported(std::int32_t i) {
  const std::size_t k = static_cast<std::size_t>(i);
  unsupported_[i] = 1;
  retention_[i] = 0.0;
  stab_scale_[i] = 0.0;
  std::fill(&kinv_[9 * k], &kinv_[9 * k] + 9, 0.0);
  std::fill(&grad_[9 * k], &grad_[9 * k] + 9, 0.0);
  std::fill(&strain_[6 * k], &strain_[6 * k] + 6, 0.0);
}

// Points that lost bonds in this evaluation (lost_bond_, the bonds in broken_now_ still marked
// intact): their stored energy before (pre-break H over every bond intact at the start) and
// after (new K^-1, H, stabilisation scale without the broken bonds). Removing bonds must only
// dissipate, so if the point's refitted state would hold more than it held, its retention
// factor drops to before/after; the difference before - after is booked as dissipated.
void CorrespondenceTerm::remove_broken_bonds(const double* u) {
  lost_rows_.clear();
  stored_before_.clear();
  for (std::int32_t i : rows_)
    if (lost_bond_[i]) {
      lost_bond_[i] = 0;
      lost_rows_.push_back(i);
      stored_before_.push_back(retention_[i] * point_energy(i, u));
    }
  for (long b : broken_now_) d_.bond_intact[b] = 0;
  broken_now_.clear();
  if (lost_rows_.empty()) return;
  for (std::int32_t i : lost_rows_) compute_shape_tensor(i);
  deformation_pass<false>(lost_rows_.data(), lost_rows_.size(), u);
  for (std::size_t r = 0; r < lost_rows_.size(); ++r) {
    const std::int32_t i = lost_rows_[r];
    const double before = stored_before_[r];
    const double after = point_energy(i, u);
    if (retention_[i] * after > before) {
      retention_[i] = before / after; // after > 0 here
      if (!(retention_[i] > 0.0)) make_unsupported(i);
    }
    dissipated_ += before - retention_[i] * after;
  }
}

// [gather_rank_values block of dissipated_] then the retention of every point in scene-id order
// (0 for points of other materials), the same on every rank.
std::vector<double> CorrespondenceTerm::checkpoint_state() const {
  std::vector<double> out = gather_rank_values(d_.comm, {dissipated_});
  const std::size_t n_points = static_cast<std::size_t>(d_.n_global);
  std::vector<double> mine(n_points, 0.0), all(n_points, 0.0);
  for (std::int32_t i : rows_) mine[static_cast<std::size_t>(d_.scene_id[i])] = retention_[i];
  // One owner per point, zeros elsewhere: the sum is the owner's value exactly.
  MPI_Allreduce(mine.data(), all.data(), static_cast<int>(n_points), MPI_DOUBLE, MPI_SUM, d_.comm);
  out.insert(out.end(), all.begin(), all.end());
  return out;
}

void CorrespondenceTerm::restore_checkpoint_state(const std::vector<double>& values) {
  if (values.size() < 2) return;
  const std::size_t block =
      2 + static_cast<std::size_t>(values[0]) * static_cast<std::size_t>(values[1]);
  if (values.size() < block) return;
  const std::vector<double> rank_block(values.begin(),
                                       values.begin() + static_cast<std::ptrdiff_t>(block));
  const std::vector<double> mine = scatter_rank_values(d_.comm, rank_block);
  if (mine.size() == 1) dissipated_ = mine[0];
  if (values.size() != block + static_cast<std::size_t>(d_.n_global)) return; // older checkpoint
  for (std::int32_t i : rows_)
    retention_[i] = values[block + static_cast<std::size_t>(d_.scene_id[i])];
}

// bond_intact (and the retention) came from a checkpoint: K^-1 and the flags of every point again.
void CorrespondenceTerm::on_restart(double /*time*/) {
  for (std::int32_t i : rows_) {
    compute_shape_tensor(i);
    if (!(retention_[i] > 0.0)) make_unsupported(i);
  }
}

// K over the intact bonds of i, its inverse, the unsupported flag, and the stabilisation scale.
void CorrespondenceTerm::compute_shape_tensor(std::int32_t i) {
  double k[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
  double weight_sum = 0.0, volume_sum = 0.0;
  const double* x = d_.x.data();
  for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
    if (!d_.bond_intact[b]) continue;
    const std::int32_t j = d_.bond_neighbor[b];
    const double xi[3] = {x[3 * j] - x[3 * i], x[3 * j + 1] - x[3 * i + 1],
                          x[3 * j + 2] - x[3 * i + 2]};
    const double w = bond_weight(b);
    for (int r = 0; r < 3; ++r)
      for (int c = 0; c < 3; ++c) k[3 * r + c] += w * xi[r] * xi[c];
    weight_sum += w;
    volume_sum += d_.volume[j];
  }
  double* kinv = &kinv_[9 * static_cast<std::size_t>(i)];
  const double rcond = invert(k, kinv);
  const bool bad = !(rcond >= unsupported_rcond) || !(retention_[i] > 0.0);
  unsupported_[i] = bad ? 1 : 0;
  if (bad) std::fill(kinv, kinv + 9, 0.0);
  double scale = 0.0;
  if (!bad) {
    if (stab_ == StabilizationKind::Littlewood)
      scale = stab_coefficient_ * bond_constant_;
    else if (stab_ == StabilizationKind::Silling2017)
      scale = stab_coefficient_ * bond_constant_ * volume_sum / weight_sum;
  }
  stab_scale_[i] = scale;
}

// Pass 1: H = F - I = (sum w eta (x) xi) K^-1, and E, for the given rows. With StretchFailure,
// bonds over the critical stretch fail here (symmetric: both ends see the same |y|); they stay
// intact (and in this H) until remove_broken_bonds has the pre-break energy.
template <bool StretchFailure>
void CorrespondenceTerm::deformation_pass(const std::int32_t* rows, std::size_t nrows,
                                          const double* u) {
  const long* offset = d_.bond_offset.data();
  const std::int32_t* neighbor = d_.bond_neighbor.data();
  const Domain::BondLengths length = d_.bond_lengths();
  std::uint8_t* intact = d_.bond_intact.data();
  const double* x = d_.x.data();
  // w V_n through the length classes into weight_class_, or per bond (load_lengths reads both).
  const Domain::BondLengths weight =
      weight_class_.empty()
          ? Domain::BondLengths{nullptr, weight_.data()}
          : Domain::BondLengths{d_.bond_length_class.data(), weight_class_.data()};
  const double sc = critical_stretch_;
#if defined(ICEPD_CORR_AVX512)
  // 8 bonds per vector: lane k of point i always takes bonds offset[i] + k, + 8 + k, ..., and the
  // lanes are summed by the fixed _mm512_reduce_add_pd tree, so each point's sum depends only on
  // its family (partition-invariant; it differs from the sequential scalar sum in the last
  // bits). The stretch test is the scalar one; failures are recorded lane by lane in bond order.
  if (u != xu_source_) fill_kernel_rows(u); // add_forces fills them once per evaluation
  const auto vector_pass = [&]<bool UniformWeight>() {
    // Plain locals: read through the closure, every bond chunk would reload them.
    const long* const offs = offset;
    const std::int32_t* const nbr = neighbor;
    const std::uint8_t* const flags = intact;
    [[maybe_unused]] const Domain::BondLengths wts = weight;
    [[maybe_unused]] const Domain::BondLengths lens = length;
    const double* xu = xu_;
    const __m512d vsc = _mm512_set1_pd(sc), one = _mm512_set1_pd(1.0), zero = _mm512_setzero_pd();
    const __m512d uniform_w = _mm512_set1_pd(uniform_weight_);
    alignas(32) std::int32_t tail[8];
    for (std::size_t r = 0; r < nrows; ++r) {
      const std::int32_t i = rows[r];
      const double* pi = xu + 8 * static_cast<long>(i);
      const __m512d xi0 = _mm512_set1_pd(pi[0]), xi1 = _mm512_set1_pd(pi[1]),
                    xi2 = _mm512_set1_pd(pi[2]);
      const __m512d ui0 = _mm512_set1_pd(pi[4]), ui1 = _mm512_set1_pd(pi[5]),
                    ui2 = _mm512_set1_pd(pi[6]);
      __m512d acc[9];
      for (__m512d& a : acc) a = zero;
      const long end = offs[i + 1];
      for (long b = offs[i]; b < end; b += 8) {
        const Lanes lanes = lanes_of(b, end, nbr, tail);
        const __mmask8 m = intact_mask(flags, b, lanes.live);
        if (!m) continue;
        __m512d row[8], col[8];
        for (int k = 0; k < 8; ++k) row[k] = _mm512_load_pd(xu + 8 * static_cast<long>(lanes.j[k]));
        transpose8<0x77>(row, col);
        const __m512d s0 = _mm512_sub_pd(col[0], xi0), s1 = _mm512_sub_pd(col[1], xi1),
                      s2 = _mm512_sub_pd(col[2], xi2);
        const __m512d e0 = _mm512_sub_pd(col[4], ui0), e1 = _mm512_sub_pd(col[5], ui1),
                      e2 = _mm512_sub_pd(col[6], ui2);
        if constexpr (StretchFailure) {
          const __m512d y0 = _mm512_add_pd(s0, e0), y1 = _mm512_add_pd(s1, e1),
                        y2 = _mm512_add_pd(s2, e2);
          const __m512d dist = _mm512_sqrt_pd(
              _mm512_fmadd_pd(y2, y2, _mm512_fmadd_pd(y1, y1, _mm512_mul_pd(y0, y0))));
          const __m512d len = load_lengths(lens, b, m, one);
          const __mmask8 broke = _mm512_mask_cmp_pd_mask(
              m, _mm512_div_pd(_mm512_sub_pd(dist, len), len), vsc, _CMP_GT_OQ);
          if (broke)
            for (int k = 0; k < 8; ++k)
              if (broke >> k & 1) { // fails now, removed by remove_broken_bonds
                broken_now_.push_back(b + k);
                lost_bond_[i] = 1;
              }
        }
        const __m512d w = UniformWeight ? uniform_w : load_lengths(wts, b, m, zero);
        const __m512d w0 = _mm512_mul_pd(w, e0), w1 = _mm512_mul_pd(w, e1),
                      w2 = _mm512_mul_pd(w, e2);
        acc[0] = _mm512_mask3_fmadd_pd(w0, s0, acc[0], m);
        acc[1] = _mm512_mask3_fmadd_pd(w0, s1, acc[1], m);
        acc[2] = _mm512_mask3_fmadd_pd(w0, s2, acc[2], m);
        acc[3] = _mm512_mask3_fmadd_pd(w1, s0, acc[3], m);
        acc[4] = _mm512_mask3_fmadd_pd(w1, s1, acc[4], m);
        acc[5] = _mm512_mask3_fmadd_pd(w1, s2, acc[5], m);
        acc[6] = _mm512_mask3_fmadd_pd(w2, s0, acc[6], m);
        acc[7] = _mm512_mask3_fmadd_pd(w2, s1, acc[7], m);
        acc[8] = _mm512_mask3_fmadd_pd(w2, s2, acc[8], m);
      }
      double n[9];
      for (int k = 0; k < 9; ++k) n[k] = _mm512_reduce_add_pd(acc[k]);
      double* h = &grad_[9 * static_cast<std::size_t>(i)];
      mat_mul(n, &kinv_[9 * static_cast<std::size_t>(i)], h); // zero for unsupported points
      green_from_gradient(h, &strain_[6 * static_cast<std::size_t>(i)]);
    }
  };
  if (uniform_weight_ > 0.0)
    vector_pass.template operator()<true>();
  else
    vector_pass.template operator()<false>();
  return;
#endif
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t i = rows[r];
    const double xi0 = x[3 * i], xi1 = x[3 * i + 1], xi2 = x[3 * i + 2];
    const double ui0 = u[3 * i], ui1 = u[3 * i + 1], ui2 = u[3 * i + 2];
    double n[9] = {0, 0, 0, 0, 0, 0, 0, 0, 0};
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double s0 = x[3 * j] - xi0, s1 = x[3 * j + 1] - xi1, s2 = x[3 * j + 2] - xi2;
      const double e0 = u[3 * j] - ui0, e1 = u[3 * j + 1] - ui1, e2 = u[3 * j + 2] - ui2;
      if constexpr (StretchFailure) {
        const double y0 = s0 + e0, y1 = s1 + e1, y2 = s2 + e2;
        const double dist = std::sqrt(y0 * y0 + y1 * y1 + y2 * y2);
        if ((dist - length[b]) / length[b] > sc) {
          broken_now_.push_back(b);
          lost_bond_[i] = 1;
        }
      }
      const double w = weight.length_class ? weight.table[weight.length_class[b]] : weight.table[b];
      const double w0 = w * e0, w1 = w * e1, w2 = w * e2;
      n[0] += w0 * s0;
      n[1] += w0 * s1;
      n[2] += w0 * s2;
      n[3] += w1 * s0;
      n[4] += w1 * s1;
      n[5] += w1 * s2;
      n[6] += w2 * s0;
      n[7] += w2 * s1;
      n[8] += w2 * s2;
    }
    double* h = &grad_[9 * static_cast<std::size_t>(i)];
    mat_mul(n, &kinv_[9 * static_cast<std::size_t>(i)], h); // zero for unsupported points
    green_from_gradient(h, &strain_[6 * static_cast<std::size_t>(i)]);
  }
}

// Eq. 9 on every intact bond of the owned rows: E_b = (E_i + E_n)/2 (a + b == b + a in IEEE,
// so both ends decide identically), E_eq^2 = 3/2 E_b':E_b'.
//
// Screening: E -> sqrt(3/2 E':E') is a seminorm, so E_eq(bond) <= (E_eq,i + E_eq,n)/2 (triangle
// inequality). A family whose E_eq,i plus the largest E_eq of any point within one cell of i
// stays below 2 E_cr cannot break, and is skipped. The bound of each point carries a margin for
// rounding: the computed bond value differs from the exact one by a few ulps of the strain's
// largest component M (the deviator subtracts the mean), so bound = E_eq (1 + tau) + tau M with
// tau = 1e-12, about 10^4 times the rounding error of these ~20 operations, and the skip test
// has the same relative margin against 2 E_cr. NaN strains give a NaN bound: never skipped.
void CorrespondenceTerm::equivalent_strain_failure() {
  std::copy(strain_.begin(), strain_.end(), strain_field_->data());
  strain_field_->exchange();
  const double* strain = strain_field_->data();
  const long* offset = d_.bond_offset.data();
  const std::int32_t* neighbor = d_.bond_neighbor.data();
  const std::uint8_t* intact = d_.bond_intact.data();
  const double limit = critical_equivalent_strain_ * critical_equivalent_strain_;

  constexpr double tau = 1e-12;
  const bool screen = screening_ && !cell_of_.empty();
  const double skip_below = 2.0 * critical_equivalent_strain_ * (1.0 - tau);
  if (screen) {
    const long nl = d_.n_local();
    double* bound = point_bound_.data();
    double* cmax = cell_max_.data();
    std::fill(cell_max_.begin(), cell_max_.end(), 0.0);
    for (long k = 0; k < nl; ++k) {
      const double* a = strain + 6 * k;
      const double mean = (a[0] + a[1] + a[2]) / 3.0;
      const double d0 = a[0] - mean, d1 = a[1] - mean, d2 = a[2] - mean;
      const double eq = std::sqrt(
          1.5 * (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (a[3] * a[3] + a[4] * a[4] + a[5] * a[5])));
      double m = 0.0;
      for (int c = 0; c < 6; ++c) m = std::max(m, std::abs(a[c]));
      double bk = eq * (1.0 + tau) + tau * m + 1e-300; // 1e-300: denormal strains
      if (!(bk <= std::numeric_limits<double>::max())) bk = std::numeric_limits<double>::infinity();
      bound[k] = bk;
      cmax[cell_of_[k]] = std::max(cmax[cell_of_[k]], bk);
    }
    const int nx = cells_[0], ny = cells_[1], nz = cells_[2];
    for (int cz = 0; cz < nz; ++cz)
      for (int cy = 0; cy < ny; ++cy)
        for (int cx = 0; cx < nx; ++cx) {
          double best = 0.0;
          for (int z = std::max(cz - 1, 0); z <= std::min(cz + 1, nz - 1); ++z)
            for (int y = std::max(cy - 1, 0); y <= std::min(cy + 1, ny - 1); ++y)
              for (int x = std::max(cx - 1, 0); x <= std::min(cx + 1, nx - 1); ++x)
                best = std::max(best, cmax[(z * ny + y) * nx + x]);
          around_max_[(cz * ny + cy) * nx + cx] = best;
        }
  }

  screened_ = 0;
  for (std::int32_t i : rows_) {
    if (screen && point_bound_[i] + around_max_[cell_of_[i]] < skip_below) {
      ++screened_;
      continue;
    }
    const double* ei = strain + 6 * i;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const double* en = strain + 6 * static_cast<long>(neighbor[b]);
      const double a0 = 0.5 * (ei[0] + en[0]), a1 = 0.5 * (ei[1] + en[1]),
                   a2 = 0.5 * (ei[2] + en[2]);
      const double a3 = 0.5 * (ei[3] + en[3]), a4 = 0.5 * (ei[4] + en[4]),
                   a5 = 0.5 * (ei[5] + en[5]);
      const double mean = (a0 + a1 + a2) / 3.0;
      const double d0 = a0 - mean, d1 = a1 - mean, d2 = a2 - mean;
      const double eq2 = 1.5 * (d0 * d0 + d1 * d1 + d2 * d2 + 2.0 * (a3 * a3 + a4 * a4 + a5 * a5));
      if (eq2 > limit) { // marked broken in remove_broken_bonds, after the pre-break energy
        broken_now_.push_back(b);
        lost_bond_[i] = 1;
      }
    }
  }
}

// Per-point stress and A = P K^-1 (+ stabilisation data) into the exchange block (owned part).
template <StabilizationKind Stab> void CorrespondenceTerm::stress_pass(double* block) {
  const int bs = block_size_;
  for (std::int32_t i : rows_) {
    double* out = block + static_cast<std::size_t>(bs) * static_cast<std::size_t>(i);
    const double* h = &grad_[9 * static_cast<std::size_t>(i)];
    const double* kinv = &kinv_[9 * static_cast<std::size_t>(i)];
    if (unsupported_[i]) {
      std::fill(out, out + bs, 0.0);
      continue;
    }
    double s[9], p[9];
    hooke(&strain_[6 * static_cast<std::size_t>(i)], lambda_, mu_, s);
    const double f[9] = {1.0 + h[0], h[1], h[2], h[3], 1.0 + h[4], h[5], h[6], h[7], 1.0 + h[8]};
    if (stress_ == StressMeasure::Paper) {
      // P = J sigma F^-T = sigma cof(F): no division, finite even where J -> 0.
      const double cof[9] = {
          f[4] * f[8] - f[5] * f[7], f[5] * f[6] - f[3] * f[8], f[3] * f[7] - f[4] * f[6],
          f[2] * f[7] - f[1] * f[8], f[0] * f[8] - f[2] * f[6], f[1] * f[6] - f[0] * f[7],
          f[1] * f[5] - f[2] * f[4], f[2] * f[3] - f[0] * f[5], f[0] * f[4] - f[1] * f[3]};
      mat_mul(s, cof, p);
    } else {
      mat_mul(f, s, p);
    }
    // The whole force state (stress and stabilisation) scaled by the retention factor.
    const double keep = retention_[i];
    double a[9];
    mat_mul(p, kinv, a);
    if constexpr (Stab == StabilizationKind::Silling2017) { // padded rows (see silling_block)
      const double k = keep * stab_scale_[i];
      std::fill(out, out + silling_block, 0.0);
      for (int c = 0; c < 9; ++c) {
        out[silling_a[c]] = keep * a[c];
        out[silling_kh[c]] = k * h[c];
      }
      out[silling_k] = k;
      continue;
    }
    for (int k = 0; k < 9; ++k) out[k] = keep * a[k];
    if constexpr (Stab != StabilizationKind::None) std::copy(h, h + 9, out + 9);
    if constexpr (Stab == StabilizationKind::Littlewood) out[18] = keep * stab_scale_[i];
    if constexpr (Stab == StabilizationKind::Wan2019) {
      // G C:K^-1 = G (lambda tr(K^-1) I + 2 mu K^-1), symmetric: xx yy zz yz xz xy.
      const double g = keep * stab_coefficient_, tr = lambda_ * (kinv[0] + kinv[4] + kinv[8]);
      out[18] = g * (tr + 2.0 * mu_ * kinv[0]);
      out[19] = g * (tr + 2.0 * mu_ * kinv[4]);
      out[20] = g * (tr + 2.0 * mu_ * kinv[8]);
      out[21] = g * 2.0 * mu_ * kinv[5];
      out[22] = g * 2.0 * mu_ * kinv[2];
      out[23] = g * 2.0 * mu_ * kinv[1];
    }
  }
}

// Pass 2: f_i = sum_n w (A_i + A_n) xi V_n (Eq. 10 with Eq. 6), plus the stabilisation pair
// force (T_i<xi_in> - T_n<xi_ni>) V_n with z_in = eta - H_i xi and z_ni = -eta + H_n xi.
template <StabilizationKind Stab>
void CorrespondenceTerm::force_pass(const double* block, const double* u, double* force) {
  const long* offset = d_.bond_offset.data();
  const std::int32_t* neighbor = d_.bond_neighbor.data();
  const std::uint8_t* intact = d_.bond_intact.data();
  const double* x = d_.x.data();
  const Domain::BondLengths weight =
      weight_class_.empty()
          ? Domain::BondLengths{nullptr, weight_.data()}
          : Domain::BondLengths{d_.bond_length_class.data(), weight_class_.data()};
  [[maybe_unused]] const Domain::BondLengths length = d_.bond_lengths();
  const long bs = block_size_;
  const auto weight_of = [&](long b) {
    return weight.length_class ? weight.table[weight.length_class[b]] : weight.table[b];
  };
#if defined(ICEPD_CORR_AVX512)
  // No stabilisation: 8 bonds per vector, lanes as in deformation_pass (the per-point sums
  // differ from the scalar order in the last bits, the same on every partition). x_j arrive as
  // 256-bit loads transposed in registers (as in the PMB kernel) and A_n as 8 unaligned 512-bit
  // rows transposed 8 x 8, A_n[8] from the rows one value on (faster than a gather: measured).
  if constexpr (Stab == StabilizationKind::None) {
    const auto vector_pass = [&]<bool UniformWeight>() {
      // Plain locals: read through the closure, every bond chunk would reload them.
      const long* const offs = offset;
      const std::int32_t* const nbr = neighbor;
      const std::uint8_t* const flags = intact;
      [[maybe_unused]] const Domain::BondLengths wts = weight;
      const double* const blk = block;
      const double* xu = xu_;
      const __m512d zero = _mm512_setzero_pd(), uniform_w = _mm512_set1_pd(uniform_weight_);
      alignas(32) std::int32_t tail[8];
      for (std::int32_t i : rows_) {
        const double* ai = blk + bs * i;
        const double* pi = xu + 8 * static_cast<long>(i);
        const __m512d xi0 = _mm512_set1_pd(pi[0]), xi1 = _mm512_set1_pd(pi[1]),
                      xi2 = _mm512_set1_pd(pi[2]);
        __m512d f0 = zero, f1 = zero, f2 = zero;
        const long end = offs[i + 1];
        for (long b = offs[i]; b < end; b += 8) {
          const Lanes lanes = lanes_of(b, end, nbr, tail);
          const __mmask8 m = intact_mask(flags, b, lanes.live);
          if (!m) continue;
          const std::int32_t* jp = lanes.j;
          const simd::Rows4 xj = simd::load_rows4(xu, 8, jp);
          const __m512d s0 = _mm512_sub_pd(xj.x, xi0), s1 = _mm512_sub_pd(xj.y, xi1),
                        s2 = _mm512_sub_pd(xj.z, xi2);
          __m512d row[8], an[9];
          for (int k = 0; k < 8; ++k) row[k] = _mm512_loadu_pd(blk + 9 * static_cast<long>(jp[k]));
          transpose8<0xff>(row, an);
          // A_n[8]: lane 7 of the rows one value further on (cheaper than a gather here).
          for (int k = 0; k < 8; ++k)
            row[k] = _mm512_loadu_pd(blk + 9 * static_cast<long>(jp[k]) + 1);
          transpose8<0x80>(row, an + 1); // its column 7 is an[8]
          __m512d p[9];
          for (int k = 0; k < 9; ++k) p[k] = _mm512_add_pd(_mm512_set1_pd(ai[k]), an[k]);
          const __m512d t0 =
              _mm512_fmadd_pd(p[2], s2, _mm512_fmadd_pd(p[1], s1, _mm512_mul_pd(p[0], s0)));
          const __m512d t1 =
              _mm512_fmadd_pd(p[5], s2, _mm512_fmadd_pd(p[4], s1, _mm512_mul_pd(p[3], s0)));
          const __m512d t2 =
              _mm512_fmadd_pd(p[8], s2, _mm512_fmadd_pd(p[7], s1, _mm512_mul_pd(p[6], s0)));
          const __m512d w = UniformWeight ? uniform_w : load_lengths(wts, b, m, zero);
          f0 = _mm512_mask3_fmadd_pd(w, t0, f0, m);
          f1 = _mm512_mask3_fmadd_pd(w, t1, f1, m);
          f2 = _mm512_mask3_fmadd_pd(w, t2, f2, m);
        }
        force[3 * i] += _mm512_reduce_add_pd(f0);
        force[3 * i + 1] += _mm512_reduce_add_pd(f1);
        force[3 * i + 2] += _mm512_reduce_add_pd(f2);
      }
    };
    if (uniform_weight_ > 0.0)
      vector_pass.template operator()<true>();
    else
      vector_pass.template operator()<false>();
    return;
  }
  // Silling 2017, one bond per 512-bit row, no transposes. Per bond, d = (xi, 0, eta, 0) from
  // the padded x/u rows. With c = w/|xi|, the pair force w (A_i + A_n) xi + c (k_i z_in - k_n
  // z_ni) expands to w A_i xi + w A_n xi + c (k_i + k_n) eta - c kH_i xi - c kH_n xi, so per point
  //   f_i = A_i sum w xi - kH_i sum c xi + k_i sum c eta + sum (w A_n xi - c kH_n xi + c k_n eta):
  // the own point's matrices are applied once to the sums. The neighbour sums run in bond order
  // on row-shaped accumulators (the silling_block rows times (xi, 0, xi, 0)), reduced per point
  // by a fixed tree: each point's force depends only on its family (partition-invariant).
  if constexpr (Stab == StabilizationKind::Silling2017) {
    if (u != xu_source_) fill_kernel_rows(u);
    // UniformWeight: w is one constant, applied to the A sums once per point.
    const auto silling_pass = [&]<bool SpringTable, bool UniformWeight>() {
      const long* const offs = offset;
      const std::int32_t* const nbr = neighbor;
      const std::uint8_t* const flags = intact;
      const double* const blk = block;
      const double* const springs = spring_table_.data();
      const std::uint8_t* const cls = d_.bond_length_class.data();
      const double* xu = xu_;
      const __m512d zero = _mm512_setzero_pd();
      for (std::int32_t i : rows_) {
        const long end = offs[i + 1];
        const __m512d xui = _mm512_load_pd(xu + 8 * static_cast<long>(i));
        // a01, a2 (lanes 0-3): A_n rows times w xi; h01, a2 (lanes 4-7): kH_n rows times c xi;
        // cd: c d; ckd: c k_n d; wd: w d.
        __m512d a01 = zero, h01 = zero, a2 = zero, cd = zero, ckd = zero, wd = zero;
        for (long b = offs[i]; b < end; ++b) {
          if (!flags[b]) continue;
          const double* an = blk + silling_block * static_cast<long>(nbr[b]);
          const __m512d d = _mm512_sub_pd(_mm512_load_pd(xu + 8 * static_cast<long>(nbr[b])), xui);
          const __m512d xx = _mm512_shuffle_f64x2(d, d, 0x44); // (xi, 0, xi, 0)
          double w, c;
          if constexpr (SpringTable) {
            w = weight.table[cls[b]]; // classed weights (the spring table needs them)
            c = springs[cls[b]];
          } else {
            w = weight_of(b);
            c = w / length[b];
          }
          const __m512d vw = _mm512_set1_pd(w), vc = _mm512_set1_pd(c);
          const __m512d wxx = UniformWeight ? xx : _mm512_mul_pd(vw, xx),
                        cxx = _mm512_mul_pd(vc, xx);
          a01 = _mm512_fmadd_pd(_mm512_loadu_pd(an), wxx, a01);
          h01 = _mm512_fmadd_pd(_mm512_loadu_pd(an + 8), cxx, h01);
          a2 = _mm512_fmadd_pd(_mm512_loadu_pd(an + 16), _mm512_mask_blend_pd(0xf0, wxx, cxx), a2);
          cd = _mm512_fmadd_pd(vc, d, cd);
          ckd = _mm512_fmadd_pd(_mm512_mul_pd(vc, _mm512_set1_pd(an[silling_k])), d, ckd);
          wd = UniformWeight ? _mm512_add_pd(wd, d) : _mm512_fmadd_pd(vw, d, wd);
        }
        alignas(64) double ra01[8], rh01[8], ra2[8], rcd[8], rckd[8], rwd[8];
        _mm512_store_pd(ra01, a01);
        _mm512_store_pd(rh01, h01);
        _mm512_store_pd(ra2, a2);
        _mm512_store_pd(rcd, cd);
        _mm512_store_pd(rckd, ckd);
        _mm512_store_pd(rwd, wd);
        const double* ai = blk + silling_block * static_cast<long>(i);
        const double ki = ai[silling_k];
        const double* sw = rwd;                                  // sum w xi (0-2)
        const double* sc = rcd;                                  // sum c xi (0-2), sum c eta (4-6)
        const double ws = UniformWeight ? uniform_weight_ : 1.0; // w not yet in the A sums
        const double neighbour[3] = {
            ws * (ra01[0] + ra01[1] + ra01[2]) - (rh01[0] + rh01[1] + rh01[2]),
            ws * (ra01[4] + ra01[5] + ra01[6]) - (rh01[4] + rh01[5] + rh01[6]),
            ws * (ra2[0] + ra2[1] + ra2[2]) - (ra2[4] + ra2[5] + ra2[6])};
        for (int r = 0; r < 3; ++r) {
          const double* a_row = ai + silling_a[3 * r];
          const double* kh_row = ai + silling_kh[3 * r];
          const double own = ws * (a_row[0] * sw[0] + a_row[1] * sw[1] + a_row[2] * sw[2]) -
                             (kh_row[0] * sc[0] + kh_row[1] * sc[1] + kh_row[2] * sc[2]) +
                             ki * sc[4 + r];
          force[3 * i + r] += own + (neighbour[r] + rckd[4 + r]);
        }
      }
    };
    if (!spring_table_.empty() && uniform_weight_ > 0.0)
      silling_pass.template operator()<true, true>();
    else if (!spring_table_.empty())
      silling_pass.template operator()<true, false>();
    else
      silling_pass.template operator()<false, false>();
    return;
  }
#endif
  if constexpr (Stab == StabilizationKind::Silling2017) { // the padded block (silling_block)
    for (std::int32_t i : rows_) {
      const double* ai = block + bs * i;
      const double xi0 = x[3 * i], xi1 = x[3 * i + 1], xi2 = x[3 * i + 2];
      const double ui0 = u[3 * i], ui1 = u[3 * i + 1], ui2 = u[3 * i + 2];
      double f[3] = {0.0, 0.0, 0.0};
      for (long b = offset[i]; b < offset[i + 1]; ++b) {
        if (!intact[b]) continue;
        const std::int32_t j = neighbor[b];
        const double* an = block + bs * j;
        const double s[3] = {x[3 * j] - xi0, x[3 * j + 1] - xi1, x[3 * j + 2] - xi2};
        const double e[3] = {u[3 * j] - ui0, u[3 * j + 1] - ui1, u[3 * j + 2] - ui2};
        const double w = weight_of(b), c = w / length[b];
        const double kk = ai[silling_k] + an[silling_k];
        for (int r = 0; r < 3; ++r) {
          double a = 0.0, kh = 0.0;
          for (int q = 0; q < 3; ++q) {
            a += (ai[silling_a[3 * r + q]] + an[silling_a[3 * r + q]]) * s[q];
            kh += (ai[silling_kh[3 * r + q]] + an[silling_kh[3 * r + q]]) * s[q];
          }
          f[r] += w * a + c * (kk * e[r] - kh); // k_i z_in - k_n z_ni
        }
      }
      for (int r = 0; r < 3; ++r) force[3 * i + r] += f[r];
    }
    return;
  }
  for (std::int32_t i : rows_) {
    const double* ai = block + bs * i;
    const double xi0 = x[3 * i], xi1 = x[3 * i + 1], xi2 = x[3 * i + 2];
    [[maybe_unused]] const double ui0 = u[3 * i], ui1 = u[3 * i + 1], ui2 = u[3 * i + 2];
    double f0 = 0.0, f1 = 0.0, f2 = 0.0;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double* an = block + bs * j;
      const double s0 = x[3 * j] - xi0, s1 = x[3 * j + 1] - xi1, s2 = x[3 * j + 2] - xi2;
      const double w = weight_of(b);
      f0 += w * ((ai[0] + an[0]) * s0 + (ai[1] + an[1]) * s1 + (ai[2] + an[2]) * s2);
      f1 += w * ((ai[3] + an[3]) * s0 + (ai[4] + an[4]) * s1 + (ai[5] + an[5]) * s2);
      f2 += w * ((ai[6] + an[6]) * s0 + (ai[7] + an[7]) * s1 + (ai[8] + an[8]) * s2);
      if constexpr (Stab != StabilizationKind::None) {
        const double e0 = u[3 * j] - ui0, e1 = u[3 * j + 1] - ui1, e2 = u[3 * j + 2] - ui2;
        const double* hi = ai + 9;
        const double* hn = an + 9;
        // z_in and z_ni (non-affine parts of the bond as seen from each end).
        const double zi0 = e0 - (hi[0] * s0 + hi[1] * s1 + hi[2] * s2);
        const double zi1 = e1 - (hi[3] * s0 + hi[4] * s1 + hi[5] * s2);
        const double zi2 = e2 - (hi[6] * s0 + hi[7] * s1 + hi[8] * s2);
        const double zn0 = -e0 + (hn[0] * s0 + hn[1] * s1 + hn[2] * s2);
        const double zn1 = -e1 + (hn[3] * s0 + hn[4] * s1 + hn[5] * s2);
        const double zn2 = -e2 + (hn[6] * s0 + hn[7] * s1 + hn[8] * s2);
        if constexpr (Stab == StabilizationKind::Littlewood) {
          // Peridigm's hourglass force: only the part along the deformed bond direction.
          const double y0 = s0 + e0, y1 = s1 + e1, y2 = s2 + e2;
          const double yy = y0 * y0 + y1 * y1 + y2 * y2;
          if (yy > 0.0) {
            const double ki = ai[18], kn = an[18];
            const double along =
                (ki * (zi0 * y0 + zi1 * y1 + zi2 * y2) - kn * (zn0 * y0 + zn1 * y1 + zn2 * y2));
            const double c = w / length[b] * along / yy;
            f0 += c * y0;
            f1 += c * y1;
            f2 += c * y2;
          }
        } else if constexpr (Stab == StabilizationKind::Wan2019) {
          const double* ci = ai + 18;
          const double* cn = an + 18;
          f0 += w * (ci[0] * zi0 + ci[5] * zi1 + ci[4] * zi2 -
                     (cn[0] * zn0 + cn[5] * zn1 + cn[4] * zn2));
          f1 += w * (ci[5] * zi0 + ci[1] * zi1 + ci[3] * zi2 -
                     (cn[5] * zn0 + cn[1] * zn1 + cn[3] * zn2));
          f2 += w * (ci[4] * zi0 + ci[3] * zi1 + ci[2] * zi2 -
                     (cn[4] * zn0 + cn[3] * zn1 + cn[2] * zn2));
        }
      }
    }
    force[3 * i] += f0;
    force[3 * i + 1] += f1;
    force[3 * i + 2] += f2;
  }
}

// u beside x in the kernels' rows, for owned and ghost points (ghosts must be current).
void CorrespondenceTerm::fill_kernel_rows(const double* u) {
  for (long k = 0; k < d_.n_local(); ++k)
    for (int a = 0; a < 3; ++a) xu_[8 * k + 4 + a] = u[3 * k + a];
  xu_source_ = u;
}

void CorrespondenceTerm::add_forces(ForceInput& in) {
  fill_kernel_rows(in.u);
  // Pass 1 (u ghosts are current): deformation of the owned rows; stretch failure inline.
  if (failure_ == FailureKind::CriticalStretch)
    deformation_pass<true>(rows_.data(), rows_.size(), in.u);
  else
    deformation_pass<false>(rows_.data(), rows_.size(), in.u);
  if (failure_ == FailureKind::EquivalentStrain) equivalent_strain_failure();
  if (failure_ != FailureKind::None) remove_broken_bonds(in.u);

  double* block = block_field_->data();
  switch (stab_) {
  case StabilizationKind::None:
    stress_pass<StabilizationKind::None>(block);
    break;
  case StabilizationKind::Littlewood:
    stress_pass<StabilizationKind::Littlewood>(block);
    break;
  case StabilizationKind::Silling2017:
    stress_pass<StabilizationKind::Silling2017>(block);
    break;
  case StabilizationKind::Wan2019:
    stress_pass<StabilizationKind::Wan2019>(block);
    break;
  }
  block_field_->begin_exchange();
  double energy = 0.0;
  if (in.want_energy) // retention x (W V + stabilisation springs) per point (overlaps the exchange)
    for (std::int32_t i : rows_) energy += retention_[i] * point_energy(i, in.u);
  block_field_->end_exchange();

  // Pass 2: force on the owned rows from A (and stabilisation data) of both bond ends.
  const double* all = block_field_->data();
  switch (stab_) {
  case StabilizationKind::None:
    force_pass<StabilizationKind::None>(all, in.u, in.force);
    break;
  case StabilizationKind::Littlewood:
    force_pass<StabilizationKind::Littlewood>(all, in.u, in.force);
    break;
  case StabilizationKind::Silling2017:
    force_pass<StabilizationKind::Silling2017>(all, in.u, in.force);
    break;
  case StabilizationKind::Wan2019:
    force_pass<StabilizationKind::Wan2019>(all, in.u, in.force);
    break;
  }
  in.energy += energy;
}

// Linearised about the reference state, a plane wave u = a exp(i k.x) at an interior point
// gives rho w^2 a = (C:(a (x) g)) g with g(k) = K^-1 sum w sin(k.xi) xi V, so
// w_c <= c_p |g|max and |g| <= ||K^-1||_2 sum w |xi| V. Bond springs of stiffness kappa (the
// stabilisation) add w_s^2 = 2 sum kappa V / rho (the Eq. 16 form). Symplectic Euler and
// velocity Verlet are stable for w dt < 2: dt = 2 / sqrt(w_c^2 + w_s^2), minimum over points.
double CorrespondenceTerm::stable_dt() const {
  const double p_modulus = lambda_ + 2.0 * mu_;
  double local = std::numeric_limits<double>::infinity();
  for (std::int32_t i : rows_) {
    if (unsupported_[i]) continue;
    double moment = 0.0, spring = 0.0;
    const double* kinv = &kinv_[9 * static_cast<std::size_t>(i)];
    double c1_norm = 0.0;
    if (stab_ == StabilizationKind::Wan2019)
      c1_norm = stab_coefficient_ * (std::abs(lambda_ * (kinv[0] + kinv[4] + kinv[8])) +
                                     2.0 * mu_ * max_symmetric_eigenvalue(kinv));
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      if (!d_.bond_intact[b]) continue;
      const double w = bond_weight(b);
      moment += w * d_.bond_length(b);
      if (stab_ == StabilizationKind::Littlewood || stab_ == StabilizationKind::Silling2017)
        spring += 2.0 * stab_scale_[i] * w / d_.bond_length(b); // both ends' springs
      else if (stab_ == StabilizationKind::Wan2019)
        spring += 2.0 * c1_norm * w;
    }
    const double g = max_symmetric_eigenvalue(kinv) * moment;
    const double w2 = p_modulus * g * g / density_ + 2.0 * spring / density_;
    if (w2 > 0.0) local = std::min(local, 2.0 / std::sqrt(w2));
  }
  double global = local;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_MIN, d_.comm);
  return global;
}

double CorrespondenceTerm::memory_bytes() const {
  const double n = static_cast<double>(d_.n_owned), nl = static_cast<double>(d_.n_local());
  return static_cast<double>(weight_.size() + weight_class_.size() + spring_table_.size()) * 8.0 +
         n * (9 + 9 + 6 + 1) * 8.0 + n * 2.0 + nl * block_size_ * 8.0 +
         (failure_ == FailureKind::EquivalentStrain ? nl * 6 * 8.0 : 0.0) +
         8.0 * static_cast<double>(xu_storage_.size() + point_bound_.size() + cell_max_.size() +
                                   around_max_.size()) +
         4.0 * static_cast<double>(cell_of_.size());
}

bool CorrespondenceTerm::provides_field(const std::string& name) const {
  return name == "von_mises_stress";
}

void CorrespondenceTerm::deformation_gradient(long i, double F[9]) const {
  const double* h = &grad_[9 * static_cast<std::size_t>(i)];
  for (int k = 0; k < 9; ++k) F[k] = h[k] + (k % 4 == 0 ? 1.0 : 0.0);
}

void CorrespondenceTerm::green_strain(long i, double E[6]) const {
  std::copy_n(&strain_[6 * static_cast<std::size_t>(i)], 6, E);
}

void CorrespondenceTerm::cauchy_stress(long i, double sigma[9]) const {
  if (unsupported_[i]) {
    std::fill(sigma, sigma + 9, 0.0);
    return;
  }
  double s[9];
  hooke(&strain_[6 * static_cast<std::size_t>(i)], lambda_, mu_, s);
  for (double& value : s) value *= retention_[i]; // the stress the point carries
  if (stress_ == StressMeasure::Paper) {          // the paper takes C:E as the Cauchy stress
    std::copy(s, s + 9, sigma);
    return;
  }
  double f[9], fs[9];
  deformation_gradient(i, f);
  const double j = f[0] * (f[4] * f[8] - f[5] * f[7]) - f[1] * (f[3] * f[8] - f[5] * f[6]) +
                   f[2] * (f[3] * f[7] - f[4] * f[6]);
  mat_mul(f, s, fs);
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c)
      sigma[3 * r + c] = j > 0.0 ? (fs[3 * r] * f[3 * c] + fs[3 * r + 1] * f[3 * c + 1] +
                                    fs[3 * r + 2] * f[3 * c + 2]) /
                                       j
                                 : 0.0;
}

void CorrespondenceTerm::point_field(const std::string& name, std::vector<double>& owned) const {
  if (name != "von_mises_stress") return;
  if (owned.size() != static_cast<std::size_t>(d_.n_owned))
    owned.assign(static_cast<std::size_t>(d_.n_owned), 0.0);
  for (std::int32_t i : rows_) {
    double s[9];
    cauchy_stress(i, s);
    const double a = s[0] - s[4], b = s[4] - s[8], c = s[8] - s[0];
    owned[i] =
        std::sqrt(0.5 * (a * a + b * b + c * c) + 3.0 * (s[1] * s[1] + s[2] * s[2] + s[5] * s[5]));
  }
}

long CorrespondenceTerm::unsupported_points() const {
  long local = 0;
  for (std::int32_t i : rows_) local += unsupported_[i];
  long global = 0;
  MPI_Allreduce(&local, &global, 1, MPI_LONG, MPI_SUM, d_.comm);
  return global;
}

std::vector<HistoryColumn> CorrespondenceTerm::history_columns() const {
  return {{"unsupported_points", HistoryColumn::Kind::Count}};
}

void CorrespondenceTerm::history_values(std::vector<double>& values) const {
  values.push_back(static_cast<double>(unsupported_points()));
}

std::string CorrespondenceTerm::unlimited_dt_reason() const {
  long points_local = static_cast<long>(rows_.size()), points = 0;
  MPI_Allreduce(&points_local, &points, 1, MPI_LONG, MPI_SUM, d_.comm);
  if (points == 0 || unsupported_points() != points) return "";
  return "every one of the " + std::to_string(points) + " points of '" + name() +
         "' is unsupported (singular shape tensor K: its family is flat, e.g. a plate one layer "
         "thick), so that term sets no stable limit and no other term does";
}

} // namespace icepd
