#include "kinoreach/condition.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kinoreach/candidates.hpp"
#include "kinoreach/tolerances.hpp"

namespace kinoreach {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
}  // namespace

ConditionWork::ConditionWork(const SetColumns& c)
    : w(c), d(3 * c.xset().nv()), dddq(c.xset().nv()), dM(c.n_rows()), dC(c.n_rows()),
      dg(c.n_rows()) {}

void row_slopes(const SetColumns& c, ConditionWork& cw, double s, Side dir) noexcept {
  const ClosedFormSet& x = c.xset();
  const std::size_t nv = x.nv(), blocks = x.rows().n_blocks;
  x.dyn().derivatives(s, dir, cw.d.data());
  std::copy(cw.d.begin(), cw.d.begin() + static_cast<std::ptrdiff_t>(nv), cw.dM.begin());
  std::copy(cw.d.begin() + static_cast<std::ptrdiff_t>(nv),
            cw.d.begin() + static_cast<std::ptrdiff_t>(2 * nv), cw.dC.begin());
  std::copy(cw.d.begin() + static_cast<std::ptrdiff_t>(2 * nv), cw.d.end(), cw.dg.begin());
  if (blocks == 0) return;
  x.dyn().third(s, dir, cw.dddq.data());
  const double* ddq = cw.w.p.raw.data() + nv;  // raw = [q', q'', M, C, g]
  for (std::size_t b = 1; b <= blocks; ++b) {
    for (std::size_t i = 0; i < nv; ++i) {
      cw.dM[b * nv + i] = ddq[i];
      cw.dC[b * nv + i] = cw.dddq[i];
      cw.dg[b * nv + i] = 0.0;
    }
  }
}

void pair_with_slope(const SetColumns& c, const ConditionWork& cw, std::size_t k,
                     double& y, double& dy) noexcept {
  const ConstantRows& rows = c.xset().rows();
  const RowValues& v = cw.w.p.v;
  const std::size_t n = c.n_rows(), i = k / n, j = k % n;
  const double si = v.M[i] >= 0.0 ? 1.0 : -1.0, sj = v.M[j] >= 0.0 ? 1.0 : -1.0;
  const double ami = si * v.M[i], amj = sj * v.M[j];
  const double u0 = si * ((si > 0 ? rows.hi[i] : rows.lo[i]) - v.g[i]);
  const double l0 = sj * ((sj > 0 ? rows.lo[j] : rows.hi[j]) - v.g[j]);
  const double ni = -si, nj = -sj;
  const double ui = ni * v.C[i], uj = nj * v.C[j];
  const double alpha = u0 * amj - l0 * ami;
  const double beta = ui * amj - uj * ami;
  if (beta == 0.0) {
    y = dy = kNaN;
    return;
  }
  y = -alpha / beta;
  const double dami = si * cw.dM[i], damj = sj * cw.dM[j];
  const double du0 = ni * cw.dg[i], dl0 = nj * cw.dg[j];
  const double dui = ni * cw.dC[i], duj = nj * cw.dC[j];
  const double d_alpha = du0 * amj + u0 * damj - dl0 * ami - l0 * dami;
  const double d_beta = dui * amj + ui * damj - duj * ami - uj * dami;
  dy = (alpha * d_beta - d_alpha * beta) / (beta * beta);
}

double condition_known(const SetColumns& c, ConditionWork& cw, bool upper, double s,
                       std::size_t k, Side direction) noexcept {
  const ClosedFormSet& x = c.xset();
  x.at(s, x.dyn().panel(s, direction), cw.w.p);
  double D = 0.0, A = 0.0;
  if (!upper) {  // C_l = 0 and its slope 0: S = 0 · 0 − A(s, 0)
    const double x2 = 0.0, m = 0.0;
    accel_bounds(x.rows(), cw.w.p.v, x2 * x2, D, A);
    return m * x2 - A;
  }
  row_slopes(c, cw, s, direction);
  double y = 0.0, dy = 0.0;
  pair_with_slope(c, cw, k, y, dy);
  const double x2 = std::sqrt(std::max(y, 0.0));
  if (!std::isfinite(x2)) return -kInf;  // an unbounded stretch is never reached: I_in
  const double m = x2 > 0.0 ? dy / (2.0 * x2) : 0.0;
  accel_bounds(x.rows(), cw.w.p.v, x2 * x2, D, A);
  return D - m * x2;  // condition (21) via S(x)
}

void zero_rows(const SetColumns& c, const SetColumns::Work& w, unsigned char* out) noexcept {
  const std::size_t nv = c.xset().nv(), k = c.n_rows();
  const std::vector<double>& M = w.p.v.M;
  for (std::size_t a = 0; a < k; a += nv) {
    double scale = 0.0;
    for (std::size_t i = a; i < a + nv; ++i) scale = std::max(scale, std::fabs(M[i]));
    for (std::size_t i = a; i < a + nv; ++i) {
      out[i] = std::fabs(M[i]) <= tol::ZERO_INERTIA_RTOL * scale ? 1 : 0;
    }
  }
}

}  // namespace kinoreach
