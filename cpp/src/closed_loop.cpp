#include "kinoreach/closed_loop.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

#include "kinoreach/tolerances.hpp"

namespace kinoreach {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

void affine_rows(const ConstantRows& rows, const RowValues& v, double* aD, double* bD,
                 double* aA, double* bA, std::size_t stride) noexcept {
  const std::size_t nv = rows.nv;
  for (std::size_t a = 0; a < rows.rows(); a += nv) {  // one group of nv rows at a time
    double scale = 0.0;
    for (std::size_t i = a; i < a + nv; ++i) scale = std::max(scale, std::fabs(v.M[i]));
    for (std::size_t i = a; i < a + nv; ++i) {
      const double M = v.M[i];
      const std::size_t o = i * stride;
      if (!(std::fabs(M) > tol::ZERO_INERTIA_RTOL * scale)) {  // its constraint acts on x
        aD[o] = -kInf;
        aA[o] = kInf;
        bD[o] = bA[o] = 0.0;
        continue;
      }
      const bool pos = M >= 0.0;
      const double t_lo = pos ? rows.lo[i] : rows.hi[i];
      const double t_hi = pos ? rows.hi[i] : rows.lo[i];
      const double b = -v.C[i] / M;
      aD[o] = (t_lo - v.g[i]) / M;
      aA[o] = (t_hi - v.g[i]) / M;
      bD[o] = bA[o] = b;
    }
  }
}

void affine_rows_batch(const PathDynamics& dyn, const ConstantRows& rows, const double* s,
                       std::size_t n, double* aD, double* bD, double* aA, double* bA) {
  const std::size_t nv = dyn.nv();
  std::vector<double> cols(5 * nv);  // [q', q'', M, C, g]
  RowValues v(rows.rows());
  for (std::size_t j = 0; j < n; ++j) {
    if (rows.n_blocks == 0) {  // the torque rows alone: M, C, g (no q', q'')
      dyn.values(s[j], Side::right, 3 * nv, 6 * nv, cols.data() + 2 * nv);
    } else {
      dyn.values(s[j], Side::right, nv, 6 * nv, cols.data());
    }
    v.fill(cols.data(), nv, rows.n_blocks);
    affine_rows(rows, v, aD + j, bD + j, aA + j, bA + j, n);
  }
}

namespace {

/// Folds row i's value w of one stage into the running extreme (v, best): NumPy's argmax
/// (`larger`) or argmin, i.e. the first extreme row, or the first NaN.
template <bool larger>
inline void fold(double w, std::size_t i, double& v, std::size_t& best) noexcept {
  if (std::isnan(v)) return;
  if (std::isnan(w) || (larger ? w > v : w < v)) {
    v = w;
    best = i;
  }
}

}  // namespace

void collocation_field(const StageRows& r, bool constant, double level, const double* Y,
                       double* F, double* J, std::int64_t* mode, double* D,
                       double* A) noexcept {
  const std::size_t K = r.K, n = r.n, st = r.row_stride;
  // D = max_i D_i (3) and A = min_i A_i (2), a row at a time over all stages (the
  // coefficients are read in their order)
  std::vector<std::size_t> row_d(n, 0), row_a(n, 0);
  for (std::size_t j = 0; j < n; ++j) {
    D[j] = r.bD[j] * Y[j] + r.aD[j];
    A[j] = r.bA[j] * Y[j] + r.aA[j];
  }
  for (std::size_t i = 1; i < K; ++i) {
    const double *aD = r.aD + i * st, *bD = r.bD + i * st;
    const double *aA = r.aA + i * st, *bA = r.bA + i * st;
    for (std::size_t j = 0; j < n; ++j) {
      fold<true>(bD[j] * Y[j] + aD[j], i, D[j], row_d[j]);
      fold<false>(bA[j] * Y[j] + aA[j], i, A[j], row_a[j]);
    }
  }
  for (std::size_t j = 0; j < n; ++j) {
    const double y = Y[j], d = D[j], a = A[j];
    const std::size_t rd = row_d[j], ra = row_a[j];
    const double dD = r.bD[rd * st + j], dA = r.bA[ra * st + j];
    const double sd = std::sqrt(std::max(y, 0.0));
    double lam, dlam = 0.0;
    std::int64_t clip = 0;
    if (constant) {
      lam = level;
    } else {  // Theorem 1's λ and its slope in y where it is not clipped
      const double width = std::min(r.zl[j] - r.zu[j], -1e-12);
      const double raw = (sd - r.zu[j]) / width;
      lam = std::min(std::max(raw, 0.0), 1.0);
      if (raw > 0.0 && raw < 1.0) dlam = 1.0 / width;
      clip = raw <= 0.0 ? 0 : (raw >= 1.0 ? 2 : 1);
    }
    F[j] = 2.0 * (d + lam * (a - d));  // (10), doubled: dy/ds = 2 s̈
    J[j] = 2.0 * (dD + lam * (dA - dD)) + (dlam != 0.0 ? (a - d) * dlam / sd : 0.0);
    mode[j] = clip + 3 * static_cast<std::int64_t>(rd + K * ra);
  }
}

}  // namespace kinoreach
