#include "kinoreach/columns.hpp"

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
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

SetColumns::SetColumns(ClosedFormSet x, std::vector<double> velocity)
    : x_(std::move(x)), velocity_(std::move(velocity)) {
  const std::size_t nv = x_.nv();
  KINOREACH_REQUIRE(velocity_.size() % nv == 0, "v_blocks",
                    "expected a multiple of nv = " + std::to_string(nv) + " values, got " +
                        std::to_string(velocity_.size()));
  for (std::size_t i = 0; i < velocity_.size(); ++i) {
    KINOREACH_REQUIRE(velocity_[i] > 0.0, "v_blocks",  // inf disables a joint; NaN fails
                      "must be > 0, got " + repr(velocity_[i]) + " at index " +
                          std::to_string(i));
  }
}

SetColumns::Work::Work(const SetColumns& c)
    : p(c.x_), absM(c.n_rows()), u0(c.n_rows()), l0(c.n_rows()), u1(c.n_rows()) {}

void SetColumns::at(double s, Side side, Work& w) const noexcept {
  x_.at(s, x_.dyn().panel(s, side), w.p);
}

void SetColumns::at_values(double s, const double* values, Work& w) const noexcept {
  const std::size_t nv = x_.nv();
  w.p.s = s;
  std::copy(values + kDq * nv, values + 6 * nv, w.p.raw.begin());
  w.p.v.fill(w.p.raw.data(), nv, x_.rows().n_blocks);
}

void SetColumns::signed_terms(Work& w) const noexcept {
  // σ_i = sign M_i (+1 at 0): u0 = σ(τ^σ − g), l0 = σ(τ^−σ − g), u1 = −σ C; the products
  // by ±1 are exact negations
  const ConstantRows& rows = x_.rows();
  const RowValues& v = w.p.v;
  for (std::size_t i = 0; i < rows.rows(); ++i) {
    const bool pos = v.M[i] >= 0.0;
    const double t_hi = pos ? rows.hi[i] : rows.lo[i];
    const double t_lo = pos ? rows.lo[i] : rows.hi[i];
    w.absM[i] = std::fabs(v.M[i]);
    w.u0[i] = pos ? t_hi - v.g[i] : -(t_hi - v.g[i]);
    w.l0[i] = pos ? t_lo - v.g[i] : -(t_lo - v.g[i]);
    w.u1[i] = pos ? -v.C[i] : v.C[i];
  }
}

void SetColumns::columns(Work& w, double* upper, double* lower) const noexcept {
  signed_terms(w);
  const std::size_t k = n_rows();
  double m_max = 0.0, u0_max = 0.0, u1_max = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    m_max = std::max(m_max, w.absM[i]);
    u0_max = std::max(u0_max, std::fabs(w.u0[i]));
    u1_max = std::max(u1_max, std::fabs(w.u1[i]));
  }
  const double tiny =
      std::max(tol::BETA_SAMPLE_RTOL * (u1_max * m_max + 1e-300), x_.beta_floor());
  const double alpha_tol = tol::ALPHA_RTOL * (u0_max * m_max);
  double y_lo = 0.0;
  bool flat_bad = false;
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = 0; j < k; ++j) {
      // eq. (7): G_ij = α_ij + β_ij ṡ², the pair form a_i |M_j| − |M_i| b_j
      const double alpha = w.u0[i] * w.absM[j] - w.absM[i] * w.l0[j];
      const double beta = w.u1[i] * w.absM[j] - w.absM[i] * w.u1[j];
      const bool neg = beta < -tiny, pos = beta > tiny;
      const double root = -(alpha / beta);
      upper[i * k + j] = neg ? root : kInf;
      if (pos) y_lo = std::max(y_lo, root);
      if (!neg && !pos && alpha < -alpha_tol) flat_bad = true;
    }
  }
  const std::size_t nv = x_.nv();
  const double* dq = w.p.raw.data();  // q' leads the raw values
  double* vel = upper + k * k;
  for (std::size_t b = 0; b < velocity_.size(); b += nv) {
    for (std::size_t i = 0; i < nv; ++i) {
      const double rate = std::fabs(dq[i]);
      const double r = velocity_[b + i] / rate;
      vel[b + i] = rate > 0.0 ? r * r : kInf;
    }
  }
  lower[0] = 0.0;
  lower[1] = flat_bad ? kInf : y_lo;
}

double SetColumns::pair_value(const Work& w, std::size_t k) const noexcept {
  const ConstantRows& rows = x_.rows();
  const RowValues& v = w.p.v;
  const std::size_t n = n_rows(), i = k / n, j = k % n;
  const double si = v.M[i] >= 0.0 ? 1.0 : -1.0, sj = v.M[j] >= 0.0 ? 1.0 : -1.0;
  const double ami = si * v.M[i], amj = sj * v.M[j];
  const double u0 = si * ((si > 0 ? rows.hi[i] : rows.lo[i]) - v.g[i]);
  const double l0 = sj * ((sj > 0 ? rows.lo[j] : rows.hi[j]) - v.g[j]);
  const double ui = -si * v.C[i], uj = -sj * v.C[j];
  const double alpha = u0 * amj - l0 * ami;
  const double beta = ui * amj - uj * ami;
  return beta == 0.0 ? kNaN : -alpha / beta;
}

std::size_t first_min(const double* x, std::size_t n) noexcept {
  // the running best in a register; NaN (v != v) ends the search at once, as in argmin
  double best_v = x[0];
  if (best_v != best_v) return 0;
  std::size_t best = 0;
  for (std::size_t i = 1; i < n; ++i) {
    const double v = x[i];
    if (v < best_v) {
      best_v = v;
      best = i;
    } else if (v != v) {
      return i;
    }
  }
  return best;
}

std::size_t first_max(const double* x, std::size_t n) noexcept {
  double best_v = x[0];
  if (best_v != best_v) return 0;
  std::size_t best = 0;
  for (std::size_t i = 1; i < n; ++i) {
    const double v = x[i];
    if (v > best_v) {
      best_v = v;
      best = i;
    } else if (v != v) {
      return i;
    }
  }
  return best;
}

}  // namespace kinoreach
