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
  const std::size_t last = dyn.n_panels() - 1;
  std::size_t k = 0;
  for (std::size_t j = 0; j < n; ++j) {
    // the panel of s (side "right"): the last one's if it holds s (the stages come in
    // order), else the cache's search
    const double x = s[j];
    if (!(dyn.start(k) <= x && (k == last || x < dyn.start(k + 1)))) {
      k = dyn.panel(x, Side::right);
    }
    if (rows.n_blocks == 0) {  // the torque rows alone: M, C, g (no q', q'')
      dyn.values_in(k, x, 3 * nv, 6 * nv, cols.data() + 2 * nv);
    } else {
      dyn.values_in(k, x, nv, 6 * nv, cols.data());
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

void linear_scan(const double* phi, const double* psi, std::size_t n, double y0, double* y) {
  constexpr std::size_t B = 64;
  y[0] = y0;
  double start = y0;
  double a[B], b[B];
  for (std::size_t lo = 0; lo < n; lo += B) {
    for (std::size_t i = 0; i < B; ++i) {  // the last block padded with the identity
      a[i] = lo + i < n ? phi[lo + i] : 1.0;
      b[i] = lo + i < n ? psi[lo + i] : 0.0;
    }
    // (a, b)_i ∘ (a, b)_{i−k}: every i at once from the old values (downwards here)
    for (std::size_t k = 1; k < B; k *= 2) {
      for (std::size_t i = B - 1; i >= k; --i) b[i] = a[i] * b[i - k] + b[i];
      for (std::size_t i = B - 1; i >= k; --i) a[i] = a[i] * a[i - k];
    }
    for (std::size_t i = 0; i < B && lo + i < n; ++i) y[lo + i + 1] = a[i] * start + b[i];
    start = a[B - 1] * start + b[B - 1];
  }
}

namespace {

/// NumPy's maximum: NaN if either is NaN.
inline double np_max(double x, double v) noexcept {
  return std::isnan(x) || std::isnan(v) ? std::numeric_limits<double>::quiet_NaN()
                                        : std::max(x, v);
}

}  // namespace

std::size_t gauss_newton(const StageRows& rows, bool constant, double level, const double* h_all,
                         double y0, const NewtonOptions& opt, double* Y, double* y_all,
                         double* F_all, std::int64_t* mode_all, double* D_all, double* A_all) {
  const std::size_t n = rows.n / 2;
  // the Butcher tableau of the 2-stage Gauss method (_collocation_grid._A)
  const double r3 = std::sqrt(3.0);
  const double a00 = 0.25, a01 = 0.25 - r3 / 6.0, a10 = 0.25 + r3 / 6.0, a11 = 0.25;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<double> last(n, inf), J(2 * n), g(2 * n), p1(n), p2(n), q1(n), q2(n), phi(n),
      psi(n), y(n + 1), nw(2 * n), change(n);
  y_all[0] = y0;
  std::size_t done = 0, hi = n;
  std::vector<std::size_t> advances{n, n};
  for (std::size_t sweep = 0; sweep < opt.sweeps; ++sweep) {
    const std::size_t lo = done;
    if (sweep >= 2) {
      const std::size_t adv = std::max(advances[advances.size() - 1],
                                       advances[advances.size() - 2]);
      hi = std::min(n, lo + std::max(opt.min_span, 4 * adv));
    }
    const std::size_t m = hi - lo;
    StageRows r = rows;  // the stages of intervals lo .. hi − 1
    r.aD += 2 * lo, r.bD += 2 * lo, r.aA += 2 * lo, r.bA += 2 * lo;
    r.zu += 2 * lo, r.zl += 2 * lo;
    r.n = 2 * m;
    double* Yw = Y + 2 * lo;
    collocation_field(r, constant, level, Yw, F_all + 2 * lo, J.data(), mode_all + 2 * lo,
                      D_all + 2 * lo, A_all + 2 * lo);
    const double* F = F_all + 2 * lo;
    for (std::size_t k = 0; k < m; ++k) {
      const double h = h_all[lo + k], J0 = J[2 * k], J1 = J[2 * k + 1];
      const double g0 = F[2 * k] - J0 * Yw[2 * k], g1 = F[2 * k + 1] - J1 * Yw[2 * k + 1];
      // (I − h A diag J) Y = y_k e + h A g, a 2×2 system per interval
      const double m11 = 1.0 - h * a00 * J0, m12 = -h * a01 * J1;
      const double m21 = -h * a10 * J0, m22 = 1.0 - h * a11 * J1;
      const double det = m11 * m22 - m12 * m21;
      const double r1 = h * (a00 * g0 + a01 * g1), r2 = h * (a10 * g0 + a11 * g1);
      p1[k] = (m22 - m12) / det;
      p2[k] = (m11 - m21) / det;
      q1[k] = (m22 * r1 - m12 * r2) / det;
      q2[k] = (m11 * r2 - m21 * r1) / det;
      phi[k] = 1.0 + 0.5 * h * (J0 * p1[k] + J1 * p2[k]);
      psi[k] = 0.5 * h * (g0 + g1 + J0 * q1[k] + J1 * q2[k]);
    }
    linear_scan(phi.data(), psi.data(), m, y_all[lo], y.data());
    std::size_t first_bad = m;
    for (std::size_t k = 0; k < m; ++k) {
      const double n0 = y[k] * p1[k] + q1[k], n1 = y[k] * p2[k] + q2[k];
      nw[2 * k] = n0;
      nw[2 * k + 1] = n1;
      const double ch = np_max(std::fabs(n0 - Yw[2 * k]), std::fabs(n1 - Yw[2 * k + 1]));
      change[k] = ch;
      // the error left after this sweep: the change itself, or change² / last once
      // Newton converges fast (from the contraction of the last two)
      const double prev = last[lo + k];
      const double rho = (prev > 0.0 && prev < inf) ? ch / prev : 1.0;
      const double left = rho < 0.5 ? ch * rho / (1.0 - rho) : ch;
      const bool ok = left <= opt.rtol * np_max(std::fabs(n0), std::fabs(n1));
      if (!ok && first_bad == m) first_bad = k;
    }
    for (std::size_t k = 0; k < m; ++k) y_all[lo + k + 1] = y[k + 1];
    done = lo + first_bad;
    advances.push_back(done - lo);
    // where the iterate is not finite or not positive, keep the last one
    for (std::size_t j = 0; j < 2 * m; ++j) {
      if (std::isfinite(nw[j]) && nw[j] > 0.0) Yw[j] = nw[j];
    }
    for (std::size_t k = 0; k < m; ++k) last[lo + k] = change[k];
    if (done == n) break;
  }
  return done;
}

}  // namespace kinoreach
