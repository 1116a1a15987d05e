#include "kinoreach/slopes.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

#include "kinoreach/candidates.hpp"
#include "kinoreach/roots.hpp"
#include "kinoreach/tolerances.hpp"

namespace kinoreach {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();

/// Second-order one-sided difference (−3 f(s) + 4 f(s + h) − f(s + 2h)) / (2h).
double one_sided(double f0, double f1, double f2, double h) noexcept {
  return (-3.0 * f0 + 4.0 * f1 - f2) / (2.0 * h);
}

/// The envelope of columns x[0..n): min (upper) or max (lower), NaN-propagating.
double envelope(const double* x, std::size_t n, bool upper) noexcept {
  double e = x[0];
  for (std::size_t i = 1; i < n; ++i) {
    e = upper ? roots::np_min(e, x[i]) : roots::np_max(e, x[i]);
  }
  return e;
}

/// d/ds of y_lo of the rows (torque_lower_slopes): the slope of the pair attaining it
/// (the first largest root of a pair with β > tiny), 0 where no pair raises it above 0.
double lower_slope(const SetColumns& c, ConditionWork& cw, std::vector<double>& roots_,
                   double beta_floor) noexcept {
  const std::size_t k = c.n_rows();
  SetColumns::Work& w = cw.w;
  const RowValues& v = w.p.v;
  const ConstantRows& rows = c.xset().rows();
  // the pair coefficients as columns() forms them
  double m_max = 0.0, u1_max = 0.0;
  for (std::size_t i = 0; i < k; ++i) {
    const bool pos = v.M[i] >= 0.0;
    const double t_hi = pos ? rows.hi[i] : rows.lo[i];
    const double t_lo = pos ? rows.lo[i] : rows.hi[i];
    w.absM[i] = std::fabs(v.M[i]);
    w.u0[i] = pos ? t_hi - v.g[i] : -(t_hi - v.g[i]);
    w.l0[i] = pos ? t_lo - v.g[i] : -(t_lo - v.g[i]);
    w.u1[i] = pos ? -v.C[i] : v.C[i];
    m_max = std::max(m_max, w.absM[i]);
    u1_max = std::max(u1_max, std::fabs(w.u1[i]));
  }
  const double tiny = std::max(tol::BETA_SAMPLE_RTOL * (u1_max * m_max + 1e-300), beta_floor);
  for (std::size_t i = 0; i < k; ++i) {
    for (std::size_t j = 0; j < k; ++j) {
      const double alpha = w.u0[i] * w.absM[j] - w.absM[i] * w.l0[j];
      const double beta = w.u1[i] * w.absM[j] - w.absM[i] * w.u1[j];
      roots_[i * k + j] = beta > tiny ? -alpha / beta : -kInf;
    }
  }
  const std::size_t arg = first_max(roots_.data(), k * k);
  if (!(std::isfinite(roots_[arg]) && roots_[arg] > 0.0)) return 0.0;
  double y = 0.0, dy = 0.0;
  pair_with_slope(c, cw, arg, y, dy);
  return dy;
}

}  // namespace

SlopeWork::SlopeWork(const SetColumns& c)
    : cw(c), next(c), up(c.n_upper()), lo(SetColumns::n_lower()), up1(c.n_upper()),
      lo1(SetColumns::n_lower()), up2(c.n_upper()), lo2(SetColumns::n_lower()),
      c0(c.n_upper()), slope(c.n_upper()), roots(c.n_rows() * c.n_rows()),
      used(c.n_upper()) {}

void boundary_slope(const SetColumns& c, SlopeWork& sw, bool upper, double s, Side direction,
                    double& value, double& slope_out) noexcept {
  const ClosedFormSet& x = c.xset();
  const double h = direction == Side::right ? tol::SLOPE_STEP : -tol::SLOPE_STEP;
  ConditionWork& cw = sw.cw;
  x.at(s, x.dyn().panel(s, direction), cw.w.p);
  c.columns(cw.w, sw.up.data(), sw.lo.data());
  const std::vector<double>& cols = upper ? sw.up : sw.lo;
  const std::size_t n = cols.size(), n_torque = upper ? c.n_rows() * c.n_rows() : 2;
  for (std::size_t k = 0; k < n; ++k) sw.c0[k] = std::sqrt(roots::np_max(cols[k], 0.0));
  const double env = envelope(sw.c0.data(), n, upper);
  const double tie = tol::TIE_RTOL * roots::np_max(std::fabs(env), tol::TIE_FLOOR);
  bool slopes_ready = false, next_ready = false;
  double lo = kInf, hi = -kInf;
  std::size_t count = 0;
  for (std::size_t k = 0; k < n; ++k) {
    sw.used[k] = 0;
    const double ck = sw.c0[k];
    if (!(std::fabs(ck - env) <= tie && std::isfinite(ck))) continue;  // not tied
    double d_sq = 0.0;
    if (k < n_torque) {
      if (upper || (k == 1 && cols[1] > 0.0)) {
        if (!slopes_ready) {
          row_slopes(c, cw, s, direction);
          slopes_ready = true;
        }
        if (upper) {
          double y = 0.0;
          pair_with_slope(c, cw, k, y, d_sq);
        } else {
          d_sq = lower_slope(c, cw, sw.roots, x.beta_floor());
        }
      }
    } else {  // a joint velocity column: one-sided differences from s + h, s + 2 h
      if (!next_ready) {
        c.at(s + h, Side::right, sw.next);
        c.columns(sw.next, sw.up1.data(), sw.lo1.data());
        c.at(s + 2.0 * h, Side::right, sw.next);
        c.columns(sw.next, sw.up2.data(), sw.lo2.data());
        next_ready = true;
      }
      d_sq = upper ? one_sided(cols[k], sw.up1[k], sw.up2[k], h)
                   : one_sided(cols[k], sw.lo1[k], sw.lo2[k], h);
    }
    const double sl = ck > 0.0 ? d_sq / (2.0 * ck) : 0.0;
    if (!std::isfinite(sl)) continue;
    sw.used[k] = 1;
    sw.slope[k] = sl;
    lo = std::min(lo, sl);
    hi = std::max(hi, sl);
    ++count;
  }
  double out = upper == (direction == Side::right) ? lo : hi;
  if (count > 1 && hi - lo > tol::SLOPE_SPREAD_RTOL * (1.0 + std::fabs(out))) {
    // a kink or a relabelling: the slope of the candidate active at s + h
    if (!next_ready) {
      c.at(s + h, Side::right, sw.next);
      c.columns(sw.next, sw.up1.data(), sw.lo1.data());
    }
    const std::size_t k_next = upper ? first_min(sw.up1.data(), n) : first_max(sw.lo1.data(), n);
    if (sw.used[k_next]) {
      out = sw.slope[k_next];
    } else {  // a one-sided difference of the envelope
      if (!next_ready) {
        c.at(s + 2.0 * h, Side::right, sw.next);
        c.columns(sw.next, sw.up2.data(), sw.lo2.data());
      }
      const double* c1 = upper ? sw.up1.data() : sw.lo1.data();
      const double* c2 = upper ? sw.up2.data() : sw.lo2.data();
      const double e1 = std::sqrt(roots::np_max(envelope(c1, n, upper), 0.0));
      const double e2 = std::sqrt(roots::np_max(envelope(c2, n, upper), 0.0));
      out = one_sided(env, e1, e2, h);
    }
  }
  value = env;
  slope_out = std::isfinite(out) && std::isfinite(env) ? out : 0.0;
}

namespace {

/// S at the point p of the rows, with x2 and m (condition (21) via S(x)).
double condition_at(const ConstantRows& rows, const RowValues& v, bool upper, double x2,
                    double m) noexcept {
  if (!std::isfinite(x2)) return -kInf;  // an unbounded stretch is never reached: I_in
  double D = 0.0, A = 0.0;
  accel_bounds(rows, v, x2 * x2, D, A);
  return upper ? D - m * x2 : m * x2 - A;
}

}  // namespace

double condition_s(const SetColumns& c, SlopeWork& sw, bool upper, double s,
                   Side direction) noexcept {
  double x2 = 0.0, m = 0.0;
  boundary_slope(c, sw, upper, s, direction, x2, m);  // leaves sw.cw at s
  return condition_at(c.xset().rows(), sw.cw.w.p.v, upper, x2, m);
}

double condition_with(const SetColumns& c, ClosedFormSet::Point& p, bool upper, double s,
                      double x2, double m) noexcept {
  const ClosedFormSet& x = c.xset();
  x.at(s, x.dyn().panel(s, Side::right), p);
  return condition_at(x.rows(), p.v, upper, x2, m);
}

}  // namespace kinoreach
