#include "icepd/models/lps.hpp"

#include "icepd/core/petsc_check.hpp"
#include "icepd/core/rank_values.hpp"
#include "icepd/core/simd.hpp"
#include "icepd/models/influence.hpp"

#include <algorithm>
#include <cmath>
#include <cstdint>
#if defined(ICEPD_SIMD_AVX512)
#include <immintrin.h>
// GCC 12 warns about the deliberately undefined vectors inside its own AVX-512 intrinsics
// (_mm512_undefined_pd, GCC PR 105593) wherever they are inlined: a false positive.
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#endif
#include <limits>
#include <sstream>
#include <stdexcept>

namespace icepd {

namespace {

// Owned values of `values` (n_local entries) to its ghost entries, through `field` (width 1).
void exchange_to_ghosts(GhostField& field, std::vector<double>& values, long n_owned) {
  std::copy(values.begin(), values.begin() + n_owned, field.data());
  field.exchange();
  std::copy(field.data() + n_owned, field.data() + values.size(), values.begin() + n_owned);
}

// w V_n per bond: from a per-class table through the Domain's 1-byte length class, or per bond.
struct BondWeights {
  const std::uint8_t* weight_class = nullptr; // null: per bond
  const double* table = nullptr;
  double operator[](long b) const { return weight_class ? table[weight_class[b]] : table[b]; }
};

// What a bond break costs: the energy the broken bond side held (docs/models.md, LPS).
template <class Scratch> struct BreakBook {
  const double* volume = nullptr;     // per local point
  const double* shear_coef = nullptr; // per local point: 15 mu / m
  double k = 0.0;
  Scratch* scratch = nullptr; // per interleaved row: the bonds broken now, e, |xi|, w V_n
  double dissipated = 0.0;    // J, added to
};

template <class Scratch> void remember_break(Scratch& s, long b, double e, double len, double wv) {
  s.bond.push_back(b);
  s.extension.push_back(e);
  s.length.push_back(len);
  s.weight.push_back(wv);
}

// The dissipation of the bonds of row i that broke in this pass (its scratch): the bond's share
// of W_i V_i in the state just before the break (every bond intact at the start of the pass),
// V_i w V_n [3k/(2m) theta |xi| e + (15mu/(2m)) (e - theta |xi|/3)^2], the terms whose sum over
// the family is W_i V_i. sum: the intact bonds' dilatation sum, broken_sum the broken ones'.
template <class Scratch>
[[gnu::noinline]] void book_breaks(std::int32_t i, double sum, double broken_sum,
                                   const double* inv_m, Scratch& s, BreakBook<Scratch>& book) {
  // Same (stored) order as the intact sum: the pre-break dilatation of the whole family.
  const double theta_before = 3.0 * inv_m[i] * (sum + broken_sum);
  double w = 0.0;
  for (std::size_t q = 0; q < s.bond.size(); ++q) {
    const double e = s.extension[q], len = s.length[q];
    const double ed = e - theta_before / 3.0 * len;
    w += s.weight[q] *
         (1.5 * book.k * inv_m[i] * theta_before * len * e + 0.5 * book.shear_coef[i] * ed * ed);
  }
  book.dissipated += w * book.volume[i];
  s.bond.clear();
  s.extension.clear();
  s.length.clear();
  s.weight.clear();
}

// The FMAs below are written out (std::fma) in the contraction GCC chose for the original
// scalar source (-ffp-contract=fast, read off its assembly), so the results stay bitwise those
// of earlier versions whatever the optimiser does to the accessors, and the AVX-512 passes can
// reproduce them operation by operation.
//
// Pass 1: dilatation of each owned point of the material over its intact bonds, in stored
// order. Bonds stretched beyond s_c break here, before they carry force; the stretch is
// computed from the same two positions at both ends, so both copies of a bond break together.
// y: 4 per local point (x, y, z, dil_coef).
template <bool Failure, class Scratch>
void dilatation_pass(const std::int32_t* rows, std::size_t nrows, const long* offset,
                     const std::int32_t* neighbor, Domain::BondLengths length, std::uint8_t* intact,
                     BondWeights weight_volume, const double* inv_m, const double* y, double sc,
                     double* theta, [[maybe_unused]] BreakBook<Scratch>& book) {
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t i = rows[r];
    const double yi0 = y[4 * i], yi1 = y[4 * i + 1], yi2 = y[4 * i + 2];
    double sum = 0.0, broken_sum = 0.0;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double d0 = y[4 * j] - yi0, d1 = y[4 * j + 1] - yi1, d2 = y[4 * j + 2] - yi2;
      const double dist = std::sqrt(std::fma(d2, d2, std::fma(d0, d0, d1 * d1)));
      const double len = length[b], wv = weight_volume[b];
      const double e = dist - len;
      if constexpr (Failure) {
        if (e > sc * len) {
          intact[b] = 0;
          broken_sum = std::fma(wv * len, e, broken_sum);
          remember_break(book.scratch[0], b, e, len, wv);
          continue;
        }
      }
      sum = std::fma(wv * len, e, sum);
    }
    theta[i] = 3.0 * inv_m[i] * sum;
    if constexpr (Failure)
      if (!book.scratch[0].bond.empty())
        book_breaks(i, sum, broken_sum, inv_m, book.scratch[0], book);
  }
}

// Pass 2: f_i = sum_n w V_n [(D_i + D_n) |xi| + (S_i + S_n) e] M, D = (3k - 5mu) theta / m,
// S = 15 mu / m. Energy W_i = k theta^2 / 2 + (S_i / 2) sum w V_n (e - theta |xi| / 3)^2.
template <bool Energy>
double force_pass(const std::int32_t* rows, std::size_t nrows, const long* offset,
                  const std::int32_t* neighbor, Domain::BondLengths length,
                  const std::uint8_t* intact, BondWeights weight_volume, const double* dil_coef,
                  const double* shear_coef, const double* theta, const double* y,
                  const double* volume, double k, double* force) {
  double energy = 0.0;
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t i = rows[r];
    const double yi0 = y[4 * i], yi1 = y[4 * i + 1], yi2 = y[4 * i + 2];
    const double di = dil_coef[i], si = shear_coef[i], third_theta = theta[i] / 3.0;
    double f0 = 0.0, f1 = 0.0, f2 = 0.0, w = 0.0;
    for (long b = offset[i]; b < offset[i + 1]; ++b) {
      if (!intact[b]) continue;
      const std::int32_t j = neighbor[b];
      const double d0 = y[4 * j] - yi0, d1 = y[4 * j + 1] - yi1, d2 = y[4 * j + 2] - yi2;
      const double dist = std::sqrt(std::fma(d2, d2, std::fma(d0, d0, d1 * d1)));
      const double len = length[b], wv = weight_volume[b];
      const double e = dist - len;
      const double t = std::fma(len, di + dil_coef[j], (si + shear_coef[j]) * e) * wv / dist;
      f0 = std::fma(t, d0, f0);
      f1 = std::fma(t, d1, f1);
      f2 = std::fma(t, d2, f2);
      if constexpr (Energy) {
        const double ed = std::fma(-third_theta, len, e);
        w = std::fma(wv * ed, ed, w);
      }
    }
    force[3 * i] += f0;
    force[3 * i + 1] += f1;
    force[3 * i + 2] += f2;
    if constexpr (Energy) energy += (0.5 * k * theta[i] * theta[i] + 0.5 * si * w) * volume[i];
  }
  return energy;
}

#if defined(ICEPD_SIMD_AVX512)
// The two passes with 8 bonds per AVX-512 vector, for classed lengths and uniform volume
// (lattices): y_j as 8 aligned 256-bit loads transposed in registers (PMB's layout, with D_j in
// the 4th slot), |xi| and w V_n from per-class tables. Every per-bond operation is the scalar
// passes' own, in their FMA contraction (GCC, -ffp-contract=fast): |y|^2 = fma(d2, d2,
// fma(d0, d0, d1 d1)), the dilatation term fma(w V |xi|, e, sum), the force factor
// (fma(|xi|, D_i + D_n, (S_i + S_n) e) w V) / |y| and f += t d. The sums themselves stay scalar
// and in bond order (8 lanes stored, then added one by one; a masked lane adds an exact zero),
// so the result is bitwise that of the scalar passes, and so partition-invariant.
struct LaneBonds {
  __mmask8 live, intact;
  __m512d d0, d1, d2, dj, len;
  __m256i cls;
};

inline LaneBonds load_bonds(long b, long end, const std::int32_t* neighbor,
                            const std::uint8_t* intact, const std::uint8_t* length_class,
                            const double* length_table, const double* y, __m512d yi0, __m512d yi1,
                            __m512d yi2) {
  LaneBonds l;
  const long left = end - b;
  l.live = left >= 8 ? __mmask8(0xff) : __mmask8((1u << left) - 1u);
  const __m128i flags = _mm_maskz_loadu_epi8(l.live, intact + b);
  l.intact = __mmask8(_mm_test_epi8_mask(flags, flags) & l.live);
  // Lanes past the family end read point 0: a valid address, masked.
  alignas(32) std::int32_t tail[8];
  const std::int32_t* jp = neighbor + b;
  if (left < 8) {
    _mm256_store_si256(reinterpret_cast<__m256i*>(tail),
                       _mm256_maskz_loadu_epi32(l.live, neighbor + b));
    jp = tail;
  }
  const simd::Rows4 yj = simd::load_rows4(y, 4, jp);
  l.d0 = _mm512_sub_pd(yj.x, yi0);
  l.d1 = _mm512_sub_pd(yj.y, yi1);
  l.d2 = _mm512_sub_pd(yj.z, yi2);
  l.dj = yj.w;
  // The class array is padded: 8 bytes are always readable.
  l.cls = _mm256_cvtepu8_epi32(_mm_loadl_epi64(reinterpret_cast<const __m128i*>(length_class + b)));
  l.len = _mm512_i32gather_pd(l.cls, length_table, 8);
  return l;
}

inline __m512d bond_distance(const LaneBonds& l) {
  return _mm512_sqrt_pd(
      _mm512_fmadd_pd(l.d2, l.d2, _mm512_fmadd_pd(l.d0, l.d0, _mm512_mul_pd(l.d1, l.d1))));
}

// One block of up to 8 bonds of a row in the dilatation pass: sum (and broken_sum) in bond
// order.
template <bool Failure, class Scratch>
[[gnu::always_inline]] inline void
dilatation_block(long b, long end, const std::int32_t* neighbor, const std::uint8_t* length_class,
                 const double* length_table, std::uint8_t* intact,
                 const double* weight_volume_class, const double* weight_length_class,
                 const double* y, __m512d yi0, __m512d yi1, __m512d yi2, __m512d vsc, double& sum,
                 [[maybe_unused]] double& broken_sum, [[maybe_unused]] Scratch& scratch) {
  const LaneBonds l =
      load_bonds(b, end, neighbor, intact, length_class, length_table, y, yi0, yi1, yi2);
  __mmask8 m = l.intact;
  if (!m) return;
  const __m512d e = _mm512_sub_pd(bond_distance(l), l.len);
  alignas(64) double e_lane[8], wl_lane[8];
  if constexpr (Failure) {
    const __mmask8 broke = _mm512_mask_cmp_pd_mask(m, e, _mm512_mul_pd(vsc, l.len), _CMP_GT_OQ);
    if (broke) {
      // Rare: book the breaks lane by lane, in bond order, and take them out of the sum.
      alignas(64) double len_lane[8];
      alignas(32) std::int32_t cls_lane[8];
      _mm512_store_pd(e_lane, e);
      _mm512_store_pd(len_lane, l.len);
      _mm256_store_si256(reinterpret_cast<__m256i*>(cls_lane), l.cls);
      for (int k = 0; k < 8; ++k) {
        if (!(broke >> k & 1)) continue;
        const double wv = weight_volume_class[cls_lane[k]], len = len_lane[k], ek = e_lane[k];
        intact[b + k] = 0;
        broken_sum = std::fma(wv * len, ek, broken_sum);
        remember_break(scratch, b + k, ek, len, wv);
      }
      m = __mmask8(m & ~broke);
    }
  }
  _mm512_store_pd(e_lane, _mm512_maskz_mov_pd(m, e));
  _mm512_store_pd(wl_lane, _mm512_i32gather_pd(l.cls, weight_length_class, 8));
  for (int k = 0; k < 8; ++k) sum = std::fma(wl_lane[k], e_lane[k], sum);
}

// Rows one at a time. Alternating the blocks of two rows (independent sum chains) was measured
// slower (docs/performance.md).
template <bool Failure, class Scratch>
void dilatation_pass_avx512(const std::int32_t* rows, std::size_t nrows, const long* offset,
                            const std::int32_t* neighbor, const std::uint8_t* length_class,
                            const double* length_table, std::uint8_t* intact,
                            const double* weight_volume_class, const double* weight_length_class,
                            const double* inv_m, const double* y, double sc, double* theta,
                            BreakBook<Scratch>& book) {
  const __m512d vsc = _mm512_set1_pd(sc);
  const auto bcast = [&](std::int32_t i, int a) { return _mm512_set1_pd(y[4 * i + a]); };
  const auto finish = [&](std::int32_t i, double sum, double broken_sum, Scratch& scratch) {
    theta[i] = 3.0 * inv_m[i] * sum;
    if constexpr (Failure)
      if (!scratch.bond.empty()) book_breaks(i, sum, broken_sum, inv_m, scratch, book);
  };
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t ia = rows[r];
    const __m512d a0 = bcast(ia, 0), a1 = bcast(ia, 1), a2 = bcast(ia, 2);
    double sum_a = 0.0, broken_a = 0.0;
    const long ea = offset[ia + 1];
    for (long ba = offset[ia]; ba < ea; ba += 8)
      dilatation_block<Failure>(ba, ea, neighbor, length_class, length_table, intact,
                                weight_volume_class, weight_length_class, y, a0, a1, a2, vsc, sum_a,
                                broken_a, book.scratch[0]);
    finish(ia, sum_a, broken_a, book.scratch[0]);
  }
}

// Per-row constants and running sums of the force pass.
struct ForceRow {
  __m512d yi0, yi1, yi2, di, si;
  double f0 = 0.0, f1 = 0.0, f2 = 0.0;
};

[[gnu::always_inline]] inline void
force_block(long b, long end, const std::int32_t* neighbor, const std::uint8_t* length_class,
            const double* length_table, const std::uint8_t* intact,
            const double* weight_volume_class, const double* shear_coef, const double* y,
            ForceRow& row) {
  const LaneBonds l = load_bonds(b, end, neighbor, intact, length_class, length_table, y, row.yi0,
                                 row.yi1, row.yi2);
  const __mmask8 m = l.intact;
  if (!m) return;
  const __m512d dist = bond_distance(l);
  const __m512d e = _mm512_sub_pd(dist, l.len);
  const __m256i jv = _mm256_maskz_loadu_epi32(l.live, neighbor + b);
  const __m512d sj = _mm512_mask_i32gather_pd(_mm512_setzero_pd(), m, jv, shear_coef, 8);
  const __m512d wv = _mm512_i32gather_pd(l.cls, weight_volume_class, 8);
  const __m512d num = _mm512_fmadd_pd(l.len, _mm512_add_pd(row.di, l.dj),
                                      _mm512_mul_pd(_mm512_add_pd(row.si, sj), e));
  const __m512d t = _mm512_maskz_div_pd(m, _mm512_mul_pd(num, wv), dist);
  alignas(64) double t_lane[8], d0_lane[8], d1_lane[8], d2_lane[8];
  _mm512_store_pd(t_lane, t);
  _mm512_store_pd(d0_lane, _mm512_maskz_mov_pd(m, l.d0));
  _mm512_store_pd(d1_lane, _mm512_maskz_mov_pd(m, l.d1));
  _mm512_store_pd(d2_lane, _mm512_maskz_mov_pd(m, l.d2));
  double f0 = row.f0, f1 = row.f1, f2 = row.f2;
  for (int k = 0; k < 8; ++k) {
    f0 = std::fma(t_lane[k], d0_lane[k], f0);
    f1 = std::fma(t_lane[k], d1_lane[k], f1);
    f2 = std::fma(t_lane[k], d2_lane[k], f2);
  }
  row.f0 = f0;
  row.f1 = f1;
  row.f2 = f2;
}

// Force pass without energy (the energy steps use the scalar pass). S_n is gathered; D_n comes
// with y_n (4th slot).
void force_pass_avx512(const std::int32_t* rows, std::size_t nrows, const long* offset,
                       const std::int32_t* neighbor, const std::uint8_t* length_class,
                       const double* length_table, const std::uint8_t* intact,
                       const double* weight_volume_class, const double* shear_coef, const double* y,
                       double* force) {
  const auto start = [&](std::int32_t i) {
    ForceRow row;
    row.yi0 = _mm512_set1_pd(y[4 * i]);
    row.yi1 = _mm512_set1_pd(y[4 * i + 1]);
    row.yi2 = _mm512_set1_pd(y[4 * i + 2]);
    row.di = _mm512_set1_pd(y[4 * i + 3]);
    row.si = _mm512_set1_pd(shear_coef[i]);
    return row;
  };
  const auto finish = [&](std::int32_t i, const ForceRow& row) {
    force[3 * i] += row.f0;
    force[3 * i + 1] += row.f1;
    force[3 * i + 2] += row.f2;
  };
  for (std::size_t r = 0; r < nrows; ++r) {
    const std::int32_t ia = rows[r];
    ForceRow a = start(ia);
    const long ea = offset[ia + 1];
    for (long ba = offset[ia]; ba < ea; ba += 8)
      force_block(ba, ea, neighbor, length_class, length_table, intact, weight_volume_class,
                  shear_coef, y, a);
    finish(ia, a);
  }
}
#endif

} // namespace

namespace {

BondWeights bond_weights(const Domain& d, const std::vector<double>& per_class,
                         const std::vector<double>& per_bond) {
  return per_class.empty() ? BondWeights{nullptr, per_bond.data()}
                           : BondWeights{d.bond_length_class.data(), per_class.data()};
}

} // namespace

LpsTerm::LpsTerm(const Scene& scene, Domain& domain, std::size_t material)
    : d_(domain), material_name_(scene.materials[material].name),
      rows_(owned_points_of_material(scene, domain, material)) {
  const Material& mat = scene.materials[material];
  const double horizon = scene.horizon();
  k_ = mat.bulk_modulus();
  mu_ = mat.shear_modulus();
  density_ = mat.density;
  influence_ = mat.influence;
  failure_ = mat.failure.kind == FailureKind::CriticalStretch;
  critical_stretch_ = mat.failure.critical_stretch;

  const long n_local = d_.n_local();
  const auto nl = static_cast<std::size_t>(n_local);
  inv_m_.assign(nl, 0.0);
  shear_coef_.assign(nl, 0.0);
  dil_coef_.assign(nl, 0.0);
  theta_.assign(nl, 0.0);
  // 4 per point plus room to start at a 64-byte boundary.
  y_storage_.assign(4 * nl + 8, 0.0);
  const auto misalign = reinterpret_cast<std::uintptr_t>(y_storage_.data()) % 64;
  y_ = y_storage_.data() + (misalign ? (64 - misalign) / sizeof(double) : 0);
  break_scratch_.resize(1);

  // w V_n depends on |xi| only when all volumes are equal (lattices): then one value per length
  // class, the same double the per-bond product gives.
  const auto& vol = d_.volume;
  const bool uniform_volume =
      !vol.empty() && std::all_of(vol.begin(), vol.end(), [&](double v) { return v == vol[0]; });
  if (d_.bond_lengths_classed() && uniform_volume) {
    for (double len : d_.length_table) {
      weight_volume_class_.push_back(influence(influence_, len, horizon) * vol[0]);
      weight_length_class_.push_back(weight_volume_class_.back() * len);
    }
    if (weight_volume_class_.empty()) weight_volume_class_.push_back(0.0); // no bonds here
  } else {
    weight_volume_.assign(static_cast<std::size_t>(d_.n_bonds()), 0.0);
  }
#if defined(ICEPD_SIMD_AVX512)
  vector_kernel_ =
      vector_kernels_allowed() && !weight_volume_class_.empty() && !d_.length_table.empty();
#endif

  // Weighted volume in the reference configuration over the whole initial family. It is not
  // updated when bonds break (as in LAMMPS peri/lps); theta then sums the intact bonds only.
  for (std::int32_t i : rows_) {
    double m = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      const double len = d_.bond_length(b);
      double wv = 0.0;
      if (weight_volume_class_.empty())
        wv = weight_volume_[b] =
            influence(influence_, len, horizon) * d_.volume[d_.bond_neighbor[b]];
      else
        wv = weight_volume_class_[d_.bond_length_class[b]];
      m += wv * len * len;
    }
    inv_m_[i] = m > 0.0 ? 1.0 / m : 0.0;
  }
  theta_field_ = std::make_unique<GhostField>(d_, 1);
  exchange_to_ghosts(*theta_field_, inv_m_, d_.n_owned);
  for (std::size_t p = 0; p < nl; ++p) shear_coef_[p] = 15.0 * mu_ * inv_m_[p];
}

LpsTerm::~LpsTerm() = default;

std::string LpsTerm::describe() const {
  static const char* kInfluenceName[] = {"constant", "delta/|xi|", "gaussian"};
  std::ostringstream o;
  o << "state-based LPS on material '" << material_name_ << "' (k = " << k_ << " Pa, mu = " << mu_
    << " Pa, influence " << kInfluenceName[static_cast<int>(influence_)] << ")";
  if (failure_) o << ", critical stretch " << critical_stretch_;
  o << "; 2 passes (dilatation, force), 2 ghost exchanges (u, theta)";
  return o.str();
}

std::vector<double> LpsTerm::weighted_volume() const {
  std::vector<double> m(inv_m_.size(), 0.0);
  for (std::size_t p = 0; p < m.size(); ++p) m[p] = inv_m_[p] > 0.0 ? 1.0 / inv_m_[p] : 0.0;
  return m;
}

void LpsTerm::energy_density(std::vector<double>& owned) const {
  owned.assign(static_cast<std::size_t>(d_.n_owned), 0.0);
  const BondWeights weight_volume = bond_weights(d_, weight_volume_class_, weight_volume_);
  for (std::int32_t i : rows_) {
    const double* yi = &y_[4 * i];
    const double third_theta = theta_[i] / 3.0;
    double w = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b) {
      if (!d_.bond_intact[b]) continue;
      const double* yj = &y_[4 * d_.bond_neighbor[b]];
      const double d0 = yj[0] - yi[0], d1 = yj[1] - yi[1], d2 = yj[2] - yi[2];
      // The force pass's energy arithmetic, FMA for FMA, so the two agree on any build.
      const double len = d_.bond_length(b);
      const double e = std::sqrt(std::fma(d2, d2, std::fma(d0, d0, d1 * d1))) - len;
      const double ed = std::fma(-third_theta, len, e);
      w = std::fma(weight_volume[b] * ed, ed, w);
    }
    owned[i] = 0.5 * k_ * theta_[i] * theta_[i] + 0.5 * shear_coef_[i] * w;
  }
}

void LpsTerm::add_forces(ForceInput& in) {
  // Current positions once per pass, 4 per point (the 4th slot takes D after the theta exchange).
  d_.padded_positions(in.u, y_);
  double* y = y_;

  const std::size_t nrows = rows_.size();
  BreakBook<BreakScratch> book{d_.volume.data(), shear_coef_.data(), k_, break_scratch_.data(),
                               0.0};
  const BondWeights weight_volume = bond_weights(d_, weight_volume_class_, weight_volume_);
  const auto dilatation = [&]<bool F>() {
#if defined(ICEPD_SIMD_AVX512)
    if (vector_kernel_) {
      dilatation_pass_avx512<F>(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                                d_.bond_length_class.data(), d_.length_table.data(),
                                d_.bond_intact.data(), weight_volume_class_.data(),
                                weight_length_class_.data(), inv_m_.data(), y, critical_stretch_,
                                theta_.data(), book);
      return;
    }
#endif
    dilatation_pass<F>(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                       d_.bond_lengths(), d_.bond_intact.data(), weight_volume, inv_m_.data(), y,
                       critical_stretch_, theta_.data(), book);
  };
  if (failure_)
    dilatation.template operator()<true>();
  else
    dilatation.template operator()<false>();
  dissipated_ += book.dissipated;
  exchange_to_ghosts(*theta_field_, theta_, d_.n_owned);
  const double c = 3.0 * k_ - 5.0 * mu_;
  for (long p = 0; p < d_.n_local(); ++p) y[4 * p + 3] = dil_coef_[p] = c * theta_[p] * inv_m_[p];

  const auto run = [&]<bool E>() {
    return force_pass<E>(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                         d_.bond_lengths(), d_.bond_intact.data(), weight_volume, dil_coef_.data(),
                         shear_coef_.data(), theta_.data(), y, d_.volume.data(), k_, in.force);
  };
  if (in.want_energy) {
    in.energy += run.template operator()<true>();
    return;
  }
#if defined(ICEPD_SIMD_AVX512)
  if (vector_kernel_) {
    force_pass_avx512(rows_.data(), nrows, d_.bond_offset.data(), d_.bond_neighbor.data(),
                      d_.bond_length_class.data(), d_.length_table.data(), d_.bond_intact.data(),
                      weight_volume_class_.data(), shear_coef_.data(), y, in.force);
    return;
  }
#endif
  in.energy += run.template operator()<false>();
}

double LpsTerm::stable_dt() const {
  // Silling & Askari (2005) form (paper Eq. 16), dt < sqrt(2 rho / sum_n V_n C_in), with the
  // bond stiffness C_in = w (beta_i + beta_n), beta = max(9k, 15mu) / m. Why: writing
  // W_i = (3k - 5mu)/6 theta^2 + (15mu / 2m) sum w e^2 V and bounding theta^2 <= (9/m) sum w e^2 V
  // (Cauchy-Schwarz) gives W_i <= (beta_i / 2) sum w e^2 V, a bond-based energy whose Gershgorin
  // bound caps the largest eigenvalue of the linearised LPS operator.
  const double beta_coef = std::max(9.0 * k_, 15.0 * mu_);
  const BondWeights weight_volume = bond_weights(d_, weight_volume_class_, weight_volume_);
  double local = std::numeric_limits<double>::infinity();
  for (std::int32_t i : rows_) {
    double sum = 0.0;
    for (long b = d_.bond_offset[i]; b < d_.bond_offset[i + 1]; ++b)
      sum += weight_volume[b] * beta_coef * (inv_m_[i] + inv_m_[d_.bond_neighbor[b]]);
    if (sum > 0.0) local = std::min(local, std::sqrt(2.0 * density_ / sum));
  }
  double global = local;
  MPI_Allreduce(&local, &global, 1, MPI_DOUBLE, MPI_MIN, d_.comm);
  return global;
}

std::vector<double> LpsTerm::checkpoint_state() const {
  return gather_rank_values(d_.comm, {dissipated_});
}

void LpsTerm::restore_checkpoint_state(const std::vector<double>& values) {
  const std::vector<double> mine = scatter_rank_values(d_.comm, values);
  if (mine.size() == 1) dissipated_ = mine[0];
}

double LpsTerm::memory_bytes() const {
  return 8.0 *
         static_cast<double>(weight_volume_.size() + weight_volume_class_.size() +
                             weight_length_class_.size() + inv_m_.size() + shear_coef_.size() +
                             dil_coef_.size() + theta_.size() + y_storage_.size());
}

} // namespace icepd
