#include "kinoreach/candidates.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "kinoreach/errors.hpp"
#include "kinoreach/tolerances.hpp"

namespace kinoreach {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

ConstantRows::ConstantRows(std::size_t nv_, std::size_t n_blocks_, std::vector<double> lo_,
                           std::vector<double> hi_)
    : nv(nv_), n_blocks(n_blocks_), lo(std::move(lo_)), hi(std::move(hi_)) {
  KINOREACH_REQUIRE(nv > 0, "nv", "must be > 0, got 0");
  const std::size_t k = nv * (1 + n_blocks);
  KINOREACH_REQUIRE(lo.size() == k, "tau_min",
          "expected nv (1 + n_blocks) = " + std::to_string(k) + " values, got " +
              std::to_string(lo.size()));
  KINOREACH_REQUIRE(hi.size() == k, "tau_max",
          "expected nv (1 + n_blocks) = " + std::to_string(k) + " values, got " +
              std::to_string(hi.size()));
  require_finite(lo.data(), k, "tau_min");
  require_finite(hi.data(), k, "tau_max");
  for (std::size_t i = 0; i < k; ++i) {
    KINOREACH_REQUIRE(lo[i] < hi[i], "tau_min",
            "row " + std::to_string(i) + " has min " + repr(lo[i]) + " >= max " + repr(hi[i]));
  }
}

void RowValues::fill(const double* dq_to_g, std::size_t nv, std::size_t n_blocks) noexcept {
  // dq_to_g holds [q', q'', M, C, g], each nv wide
  const double* dq = dq_to_g;
  const double* ddq = dq_to_g + nv;
  const double* m = dq_to_g + 2 * nv;
  const double* c = dq_to_g + 3 * nv;
  const double* gg = dq_to_g + 4 * nv;
  std::copy(m, m + nv, M.begin());
  std::copy(c, c + nv, C.begin());
  std::copy(gg, gg + nv, g.begin());
  for (std::size_t b = 1; b <= n_blocks; ++b) {  // acceleration rows (q', q'', 0)
    const auto off = static_cast<std::ptrdiff_t>(b * nv);
    std::copy(dq, dq + nv, M.begin() + off);
    std::copy(ddq, ddq + nv, C.begin() + off);
    std::fill(g.begin() + off, g.begin() + off + static_cast<std::ptrdiff_t>(nv), 0.0);
  }
}

void accel_candidates(const ConstantRows& rows, const RowValues& v, double y, double* D,
                      double* A) noexcept {
  const std::size_t nv = rows.nv;
  for (std::size_t a = 0; a < rows.rows(); a += nv) {  // one group of nv rows at a time
    double scale = 0.0;
    for (std::size_t i = a; i < a + nv; ++i) scale = std::max(scale, std::fabs(v.M[i]));
    const double thresh = tol::ZERO_INERTIA_RTOL * scale;
    for (std::size_t i = a; i < a + nv; ++i) {
      const double m = v.M[i];
      if (!(std::fabs(m) > thresh)) {  // zero inertia: no bound on s̈ from this row
        D[i] = -kInf;
        A[i] = kInf;
        continue;
      }
      const bool pos = m >= 0.0;
      const double t_lo = pos ? rows.lo[i] : rows.hi[i];
      const double t_hi = pos ? rows.hi[i] : rows.lo[i];
      const double b = -v.C[i] / m;  // eqs. (2)-(3): s̈ = (τ − g − C ṡ²) / M
      D[i] = (t_lo - v.g[i]) / m + b * y;
      A[i] = (t_hi - v.g[i]) / m + b * y;
    }
  }
}

void accel_bounds(const ConstantRows& rows, const RowValues& v, double y, double& D,
                  double& A) noexcept {
  // the per-row candidates in two small stack-free passes (K is a few dozen at most)
  const std::size_t k = rows.rows();
  double d_max = -kInf, a_min = kInf;
  const std::size_t nv = rows.nv;
  for (std::size_t a = 0; a < k; a += nv) {
    double scale = 0.0;
    for (std::size_t i = a; i < a + nv; ++i) scale = std::max(scale, std::fabs(v.M[i]));
    const double thresh = tol::ZERO_INERTIA_RTOL * scale;
    for (std::size_t i = a; i < a + nv; ++i) {
      const double m = v.M[i];
      if (!(std::fabs(m) > thresh)) continue;
      const bool pos = m >= 0.0;
      const double t_lo = pos ? rows.lo[i] : rows.hi[i];
      const double t_hi = pos ? rows.hi[i] : rows.lo[i];
      const double b = -v.C[i] / m;
      d_max = std::max(d_max, (t_lo - v.g[i]) / m + b * y);  // D = max_i D_i (3)
      a_min = std::min(a_min, (t_hi - v.g[i]) / m + b * y);  // A = min_i A_i (2)
    }
  }
  D = d_max;
  A = a_min;
}

void torque_sq_envelope(const ConstantRows& rows, const RowValues& v, double beta_floor,
                        EnvelopeWork& w, double& y_lo, double& y_hi) noexcept {
  const std::size_t k = rows.rows();
  double m_max = 0.0, u0_max = 0.0, u1_max = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    // σ_i (τ − g_i) and −σ_i C_i with σ_i = ±1: the products by ±1 are exact negations
    const double m = v.M[i];
    const bool pos = m >= 0.0;
    const double t_hi = pos ? rows.hi[i] : rows.lo[i];
    const double t_lo = pos ? rows.lo[i] : rows.hi[i];
    w.absM[i] = std::fabs(m);
    w.u0[i] = pos ? t_hi - v.g[i] : -(t_hi - v.g[i]);
    w.l0[i] = pos ? t_lo - v.g[i] : -(t_lo - v.g[i]);
    w.u1[i] = pos ? -v.C[i] : v.C[i];
    m_max = std::max(m_max, w.absM[i]);
    u0_max = std::max(u0_max, std::fabs(w.u0[i]));
    u1_max = std::max(u1_max, std::fabs(w.u1[i]));
  }
  const double tiny = std::max(tol::BETA_SAMPLE_RTOL * (u1_max * m_max + 1e-300), beta_floor);
  const double alpha_tol = tol::ALPHA_RTOL * (u0_max * m_max);
  bool flat_bad = false;
  double lower = 0.0, upper = kInf;
  for (std::size_t i = 0; i < k; ++i) {
    const double mi = w.absM[i], u0i = w.u0[i], l0i = w.l0[i], u1i = w.u1[i];
    // the diagonal pair (β_ii = 0): τ_max,i < τ_min,i beyond rounding
    if (u0i * mi - mi * l0i < -alpha_tol) flat_bad = true;
    for (std::size_t j = i + 1; j < k; ++j) {
      const double mj = w.absM[j];
      const double beta = u1i * mj - mi * w.u1[j];
      const double a_ij = u0i * mj - mi * w.l0[j];
      const double a_ji = w.u0[j] * mi - mj * l0i;
      if (beta < -tiny) {  // (i, j) bounds ṡ² from above, (j, i) from below (7)
        upper = std::min(upper, -(a_ij / beta));
        lower = std::max(lower, a_ji / beta);
      } else if (beta > tiny) {
        upper = std::min(upper, a_ji / beta);
        lower = std::max(lower, -(a_ij / beta));
      } else if (a_ij < -alpha_tol || a_ji < -alpha_tol) {
        flat_bad = true;  // speed-independent and violated at every ṡ
      }
    }
  }
  y_lo = flat_bad ? kInf : lower;
  y_hi = upper;
}

void joint_velocity_sq(const double* dq, const double* v_max, std::size_t nv,
                       double* out) noexcept {
  for (std::size_t i = 0; i < nv; ++i) {
    const double rate = std::fabs(dq[i]);
    if (rate > 0.0) {
      const double r = v_max[i] / rate;
      out[i] = r * r;
    } else {
      out[i] = kInf;
    }
  }
}

// ---------------------------------------------------------------- batches
namespace {

/// The rows at s from the cache: columns q' .. g of the stacked values.
void rows_at(const PathDynamics& dyn, const ConstantRows& rows, double s, Side side,
             std::vector<double>& stacked, RowValues& v) noexcept {
  const std::size_t nv = dyn.nv();
  dyn.values(s, side, kDq * nv, 6 * nv, stacked.data());
  v.fill(stacked.data(), nv, rows.n_blocks);
}

}  // namespace

void accel_bounds_batch(const PathDynamics& dyn, const ConstantRows& rows, const double* s,
                        const double* sd, std::size_t n, Side side, double* D, double* A) {
  std::vector<double> stacked(5 * dyn.nv());
  RowValues v(rows.rows());
  for (std::size_t p = 0; p < n; ++p) {
    rows_at(dyn, rows, s[p], side, stacked, v);
    accel_bounds(rows, v, sd[p] * sd[p], D[p], A[p]);
  }
}

void accel_candidates_batch(const PathDynamics& dyn, const ConstantRows& rows,
                            const double* s, const double* sd, std::size_t n, Side side,
                            double* D, double* A) {
  std::vector<double> stacked(5 * dyn.nv());
  RowValues v(rows.rows());
  const std::size_t k = rows.rows();
  for (std::size_t p = 0; p < n; ++p) {
    rows_at(dyn, rows, s[p], side, stacked, v);
    accel_candidates(rows, v, sd[p] * sd[p], D + p * k, A + p * k);
  }
}

void torque_sq_envelope_batch(const PathDynamics& dyn, const ConstantRows& rows,
                              const double* s, std::size_t n, Side side, double beta_floor,
                              double* y_lo, double* y_hi) {
  std::vector<double> stacked(5 * dyn.nv());
  RowValues v(rows.rows());
  EnvelopeWork work(rows.rows());
  for (std::size_t p = 0; p < n; ++p) {
    rows_at(dyn, rows, s[p], side, stacked, v);
    torque_sq_envelope(rows, v, beta_floor, work, y_lo[p], y_hi[p]);
  }
}

void joint_velocity_sq_batch(const PathDynamics& dyn, const double* v_max, const double* s,
                             std::size_t n, Side side, double* out) {
  const std::size_t nv = dyn.nv();
  std::vector<double> dq(nv);
  for (std::size_t p = 0; p < n; ++p) {
    dyn.values(s[p], side, kDq * nv, 2 * nv, dq.data());
    joint_velocity_sq(dq.data(), v_max, nv, out + p * nv);
  }
}

}  // namespace kinoreach
