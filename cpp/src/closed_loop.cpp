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
    dyn.values(s[j], Side::right, nv, 6 * nv, cols.data());
    v.fill(cols.data(), nv, rows.n_blocks);
    affine_rows(rows, v, aD + j, bD + j, aA + j, bA + j, n);
  }
}

namespace {

/// Index of the largest (`larger`) or smallest value of x[0], x[stride], ...: the first
/// one, or the first NaN (NumPy's argmax / argmin).
template <bool larger>
std::size_t extreme_row(const double* x, std::size_t K, std::size_t stride) noexcept {
  std::size_t best = 0;
  double v = x[0];
  if (std::isnan(v)) return 0;
  for (std::size_t i = 1; i < K; ++i) {
    const double w = x[i * stride];
    if (std::isnan(w)) return i;
    if (larger ? w > v : w < v) {
      best = i;
      v = w;
    }
  }
  return best;
}

}  // namespace

void collocation_field(const StageRows& r, bool constant, double level, const double* Y,
                       double* F, double* J, std::int64_t* mode, double* D,
                       double* A) noexcept {
  const std::size_t K = r.K, st = r.row_stride;
  std::vector<double> Di(K), Ai(K);
  for (std::size_t j = 0; j < r.n; ++j) {
    const double y = Y[j];
    for (std::size_t i = 0; i < K; ++i) {
      Di[i] = r.bD[i * st + j] * y + r.aD[i * st + j];
      Ai[i] = r.bA[i * st + j] * y + r.aA[i * st + j];
    }
    const std::size_t rd = extreme_row<true>(Di.data(), K, 1);
    const std::size_t ra = extreme_row<false>(Ai.data(), K, 1);
    const double d = Di[rd], a = Ai[ra];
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
    D[j] = d;
    A[j] = a;
  }
}

}  // namespace kinoreach
