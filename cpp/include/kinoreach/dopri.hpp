// The integrator of the extreme trajectories (eqs. (12)-(14)): Dormand and Prince's
// explicit Runge-Kutta method of order 8 with its error estimators of orders 5 and 3 and
// its dense output of order 7 (DOP853, Hairer, Nørsett and Wanner, Solving Ordinary
// Differential Equations I, Sec. II.10), for one scalar state: y = ṡ² with s as the
// independent variable, dy/ds = 2u (docs/paper_map.md, departure 1).
//
// Why DOP853: the reference integrates with scipy's DOP853 at rtol ~1e-10, where an
// order-8 method takes ~20x fewer steps than Dormand-Prince 5(4) (steps scale as
// tol^(-1/8) against tol^(-1/5)); its dense output is accurate to the integration
// tolerance over a whole step, which the exits, switches and grid checks need (they are
// located on it), and it costs 3 extra stages per step. The step control and the initial
// step are scipy's (scipy.integrate._ivp.rk, common.select_initial_step) line for line,
// so both engines take comparable steps; the coefficients are scipy's
// dop853_coefficients in full double precision.
//
// Events: brent() finds a sign change of a scalar function (the distance to a boundary of
// X, a switch margin) on the dense output, and keeps the end of the final bracket on the
// side the caller names (inside X), as the reference does at a jump of the boundary.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

namespace kinoreach::dopri {

namespace coef {
inline constexpr std::size_t kStages = 12;  // of the order-8 step (the 13th is f_new)
inline constexpr double C[16] = {
    0.0, 0.05260015195876773, 0.0789002279381516, 0.1183503419072274, 0.2816496580927726,
    0.3333333333333333, 0.25, 0.3076923076923077, 0.6512820512820513, 0.6,
    0.8571428571428571, 1.0, 1.0, 0.1, 0.2, 0.7777777777777778};
// A[i][j], j < i: stage i from the stages before it (rows 13-15: the dense output's)
inline constexpr double A[16][15] = {
    {},
    {0.05260015195876773},
    {0.0197250569845379, 0.0591751709536137},
    {0.02958758547680685, 0.0, 0.08876275643042054},
    {0.2413651341592667, 0.0, -0.8845494793282861, 0.924834003261792},
    {0.037037037037037035, 0.0, 0.0, 0.17082860872947386, 0.12546768756682242},
    {0.037109375, 0.0, 0.0, 0.17025221101954405, 0.06021653898045596, -0.017578125},
    {0.03709200011850479, 0.0, 0.0, 0.17038392571223998, 0.10726203044637328,
     -0.015319437748624402, 0.008273789163814023},
    {0.6241109587160757, 0.0, 0.0, -3.3608926294469414, -0.868219346841726,
     27.59209969944671, 20.154067550477894, -43.48988418106996},
    {0.47766253643826434, 0.0, 0.0, -2.4881146199716677, -0.590290826836843,
     21.230051448181193, 15.279233632882423, -33.28821096898486, -0.020331201708508627},
    {-0.9371424300859873, 0.0, 0.0, 5.186372428844064, 1.0914373489967295,
     -8.149787010746927, -18.52006565999696, 22.739487099350505, 2.4936055526796523,
     -3.0467644718982196},
    {2.273310147516538, 0.0, 0.0, -10.53449546673725, -2.0008720582248625,
     -17.9589318631188, 27.94888452941996, -2.8589982771350235, -8.87285693353063,
     12.360567175794303, 0.6433927460157636},
    {0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
     -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
     0.04471061572777259},
    {0.056167502283047954, 0.0, 0.0, 0.0, 0.0, 0.0, 0.25350021021662483,
     -0.2462390374708025, -0.12419142326381637, 0.15329179827876568, 0.00820105229563469,
     0.007567897660545699, -0.008298},
    {0.03183464816350214, 0.0, 0.0, 0.0, 0.0, 0.028300909672366776, 0.053541988307438566,
     -0.05492374857139099, 0.0, 0.0, -0.00010834732869724932, 0.0003825710908356584,
     -0.00034046500868740456, 0.1413124436746325},
    {-0.42889630158379194, 0.0, 0.0, 0.0, 0.0, -4.697621415361164, 7.683421196062599,
     4.06898981839711, 0.3567271874552811, 0.0, 0.0, 0.0, -0.0013990241651590145,
     2.9475147891527724, -9.15095847217987}};
inline constexpr double B[12] = {
    0.054293734116568765, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
    -5.801203960010585, 0.3111643669578199, -0.1521609496625161, 0.20136540080403034,
    0.04471061572777259};
inline constexpr double E3[13] = {
    -0.18980075407240762, 0.0, 0.0, 0.0, 0.0, 4.450312892752409, 1.8915178993145003,
    -5.801203960010585, -0.4226823213237919, -0.1521609496625161, 0.20136540080403034,
    0.02265179219836082, 0.0};
inline constexpr double E5[13] = {
    0.01312004499419488, 0.0, 0.0, 0.0, 0.0, -1.2251564463762044, -0.4957589496572502,
    1.6643771824549864, -0.35032884874997366, 0.3341791187130175, 0.08192320648511571,
    -0.022355307863886294, 0.0};
inline constexpr double D[4][16] = {
    {-8.428938276109013, 0.0, 0.0, 0.0, 0.0, 0.5667149535193777, -3.0689499459498917,
     2.38466765651207, 2.117034582445028, -0.871391583777973, 2.2404374302607883,
     0.6315787787694688, -0.08899033645133331, 18.148505520854727, -9.194632392478356,
     -4.436036387594894},
    {10.427508642579134, 0.0, 0.0, 0.0, 0.0, 242.28349177525817, 165.20045171727028,
     -374.5467547226902, -22.113666853125306, 7.733432668472264, -30.674084731089398,
     -9.332130526430229, 15.697238121770845, -31.139403219565178, -9.35292435884448,
     35.81684148639408},
    {19.985053242002433, 0.0, 0.0, 0.0, 0.0, -387.0373087493518, -189.17813819516758,
     527.8081592054236, -11.57390253995963, 6.8812326946963, -1.0006050966910838,
     0.7777137798053443, -2.778205752353508, -60.19669523126412, 84.32040550667716,
     11.99229113618279},
    {-25.69393346270375, 0.0, 0.0, 0.0, 0.0, -154.18974869023643, -231.5293791760455,
     357.6391179106141, 93.40532418362432, -37.45832313645163, 104.0996495089623,
     29.8402934266605, -43.53345659001114, 96.32455395918828, -39.17726167561544,
     -149.72683625798564}};
}  // namespace coef

/// Power of the dense output: F[0..7) per step.
inline constexpr std::size_t kDensePower = 7;

/// The dense output of one step from (s_old, y_old) over h (h < 0 going left), valid on
/// [s_old + h, s_old]: y(s) = y_old + x (1 − x) x (1 − x) ... with x = (s − s_old) / h,
/// the nested form scipy's Dop853DenseOutput evaluates.
struct DenseStep {
  double s_old = 0.0, h = 0.0, y_old = 0.0;
  double F[kDensePower] = {};

  double operator()(double s) const noexcept { return eval(s_old, h, y_old, F, s); }

  static double eval(double s_old, double h, double y_old, const double* F,
                     double s) noexcept {
    const double x = (s - s_old) / h;
    double y = 0.0;
    for (std::size_t i = 0; i < kDensePower; ++i) {
      y += F[kDensePower - 1 - i];
      y *= (i % 2 == 0) ? x : 1.0 - x;
    }
    return y + y_old;
  }
};

/// Tolerances: the error of a step is below atol + rtol |y|; steps at most max_step.
struct Tolerances {
  double rtol = 1e-10, atol = 1e-10, max_step = 0.05;
};

/// One accepted step, or why none was taken.
enum class StepResult { accepted, too_small };

/// DOP853 for one scalar state y(s), integrating towards smaller or larger s. `Rhs` is
/// callable as rhs(s, y) -> dy/ds. The state between steps: s, y, f = rhs(s, y) and the
/// size h_abs of the next step; step() advances to at most `bound`.
template <class Rhs>
class Dop853 {
 public:
  Dop853(Rhs& rhs, Tolerances tol) : rhs_(rhs), tol_(tol) {}

  double s = 0.0, y = 0.0, f = 0.0, h_abs = 0.0;
  /// number of right-hand side evaluations so far
  std::size_t n_rhs = 0;
  /// the dense output of the last accepted step
  DenseStep dense;
  /// dy/ds at the end of the last accepted step (before the caller moves on)
  double f_new = 0.0;

  /// Start at (s0, y0) with f0 = rhs(s0, y0): the first step scipy's
  /// select_initial_step would take towards `bound` (an order-7 error estimate).
  void start(double s0, double y0, double f0, double bound) {
    s = s0;
    y = y0;
    f = f0;
    const double length = std::fabs(bound - s0);
    if (length == 0.0) {
      h_abs = 0.0;
      return;
    }
    const double dir = bound < s0 ? -1.0 : 1.0;
    const double scale = tol_.atol + std::fabs(y0) * tol_.rtol;
    const double d0 = std::fabs(y0) / scale, d1 = std::fabs(f0) / scale;
    double h0 = (d0 < 1e-5 || d1 < 1e-5) ? 1e-6 : 0.01 * d0 / d1;
    h0 = std::min(h0, length);
    const double f1 = call(s0 + h0 * dir, y0 + h0 * dir * f0);
    const double d2 = std::fabs(f1 - f0) / scale / h0;
    const double h1 = (d1 <= 1e-15 && d2 <= 1e-15) ? std::max(1e-6, h0 * 1e-3)
                                                   : std::pow(0.01 / std::max(d1, d2), 1.0 / 8.0);
    h_abs = std::min({100.0 * h0, h1, length, tol_.max_step});
  }

  /// One step towards `bound` (never past it), retried with smaller steps until its error
  /// estimate is below 1; too_small when the step falls below 10 ulps of s (the
  /// trajectory stalled at a singularity of the right-hand side).
  StepResult step(double bound) {
    constexpr double kSafety = 0.9, kMinFactor = 0.2, kMaxFactor = 10.0;
    constexpr double kExponent = -1.0 / 8.0;  // error estimator of order 7
    const double dir = bound < s ? -1.0 : 1.0;
    const double min_step =
        10.0 * std::fabs(std::nextafter(s, dir * std::numeric_limits<double>::infinity()) - s);
    double h_a = std::min(std::max(h_abs, min_step), tol_.max_step);
    bool rejected = false;
    for (;;) {
      if (h_a < min_step) return StepResult::too_small;
      double s_new = s + h_a * dir;
      if (dir * (s_new - bound) > 0.0) s_new = bound;
      const double h = s_new - s;
      h_a = std::fabs(h);
      const double y_new = stages(h, s_new);
      const double scale = tol_.atol + std::max(std::fabs(y), std::fabs(y_new)) * tol_.rtol;
      double e5 = 0.0, e3 = 0.0;
      for (std::size_t i = 0; i <= coef::kStages; ++i) {
        e5 += K_[i] * coef::E5[i];
        e3 += K_[i] * coef::E3[i];
      }
      e5 /= scale;
      e3 /= scale;
      const double e5sq = e5 * e5, e3sq = e3 * e3;
      const double norm =
          (e5sq == 0.0 && e3sq == 0.0) ? 0.0 : h_a * e5sq / std::sqrt(e5sq + 0.01 * e3sq);
      if (norm < 1.0) {
        double factor =
            norm == 0.0 ? kMaxFactor : std::min(kMaxFactor, kSafety * std::pow(norm, kExponent));
        if (rejected) factor = std::min(1.0, factor);
        finish_dense(h, y_new);
        s = s_new;
        y = y_new;
        f = f_new;
        h_abs = h_a * factor;
        return StepResult::accepted;
      }
      h_a *= std::max(kMinFactor, kSafety * std::pow(norm, kExponent));
      rejected = true;
    }
  }

 private:
  double call(double s_, double y_) {
    ++n_rhs;
    return rhs_(s_, y_);
  }

  // the 12 stages of the step and f_new = rhs(s + h, y_new) in K_[12]; returns y_new
  double stages(double h, double s_new) {
    K_[0] = f;
    for (std::size_t i = 1; i < coef::kStages; ++i) {
      double dy = 0.0;
      for (std::size_t j = 0; j < i; ++j) dy += K_[j] * coef::A[i][j];
      K_[i] = call(s + coef::C[i] * h, y + dy * h);
    }
    double acc = 0.0;
    for (std::size_t j = 0; j < coef::kStages; ++j) acc += K_[j] * coef::B[j];
    const double y_new = y + h * acc;
    f_new = call(s_new, y_new);
    K_[coef::kStages] = f_new;
    return y_new;
  }

  // the 3 extra stages and the 7 coefficients of the dense output
  void finish_dense(double h, double y_new) {
    for (std::size_t i = coef::kStages + 1; i < 16; ++i) {
      double dy = 0.0;
      for (std::size_t j = 0; j < i; ++j) dy += K_[j] * coef::A[i][j];
      K_[i] = call(s + coef::C[i] * h, y + dy * h);
    }
    const double delta = y_new - y;
    dense.s_old = s;
    dense.h = h;
    dense.y_old = y;
    dense.F[0] = delta;
    dense.F[1] = h * K_[0] - delta;
    dense.F[2] = 2.0 * delta - h * (f_new + K_[0]);
    for (std::size_t r = 0; r < 4; ++r) {
      double acc = 0.0;
      for (std::size_t j = 0; j < 16; ++j) acc += coef::D[r][j] * K_[j];
      dense.F[3 + r] = h * acc;
    }
  }

  Rhs& rhs_;
  Tolerances tol_;
  double K_[16] = {};
};

/// A root of fn in the bracket [a, b] (fa = fn(a), fb = fn(b) of opposite signs) by
/// Brent's method to |x − root| <= xtol + 4 eps |x| (scipy's brentq), returning the end
/// of the final bracket on b's side of the root (sign(fn) == sign(fb)): with b inside X,
/// a point inside X even where fn jumps at the root. At most max_iter iterations.
template <class Fn>
double brent(Fn&& fn, double a, double b, double fa, double fb, double xtol,
             int max_iter = 200) {
  const double want = fb;  // the sign to keep
  if (fa == 0.0) return a;
  if (fb == 0.0) return b;
  constexpr double kRtol = 4.0 * std::numeric_limits<double>::epsilon();
  // zeroin: xb the best estimate, xc the contrapoint (fn(xb) fn(xc) < 0)
  double xpre = a, xcur = b, fpre = fa, fcur = fb, xblk = 0.0, fblk = 0.0, spre = 0.0,
         scur = 0.0;
  for (int it = 0; it < max_iter; ++it) {
    if (fpre != 0.0 && fcur != 0.0 && std::signbit(fpre) != std::signbit(fcur)) {
      xblk = xpre;
      fblk = fpre;
      spre = scur = xcur - xpre;
    }
    if (std::fabs(fblk) < std::fabs(fcur)) {
      xpre = xcur;
      xcur = xblk;
      xblk = xpre;
      fpre = fcur;
      fcur = fblk;
      fblk = fpre;
    }
    const double delta = 0.5 * (xtol + kRtol * std::fabs(xcur));
    const double sbis = 0.5 * (xblk - xcur);
    if (fcur == 0.0 || std::fabs(sbis) < delta) break;
    if (std::fabs(spre) > delta && std::fabs(fcur) < std::fabs(fpre)) {
      double stry;
      if (xpre == xblk) {
        stry = -fcur * (xcur - xpre) / (fcur - fpre);  // secant
      } else {  // inverse quadratic interpolation
        const double dpre = (fpre - fcur) / (xpre - xcur);
        const double dblk = (fblk - fcur) / (xblk - xcur);
        stry = -fcur * (fblk * dblk - fpre * dpre) / (dblk * dpre * (fblk - fpre));
      }
      if (2.0 * std::fabs(stry) < std::min(std::fabs(spre), 3.0 * std::fabs(sbis) - delta)) {
        spre = scur;
        scur = stry;
      } else {
        spre = sbis;
        scur = sbis;
      }
    } else {
      spre = sbis;
      scur = sbis;
    }
    xpre = xcur;
    fpre = fcur;
    if (std::fabs(scur) > delta) {
      xcur += scur;
    } else {
      xcur += (sbis > 0.0 ? delta : -delta);
    }
    fcur = fn(xcur);
  }
  // xcur and xblk bracket the root: keep the one on the wanted side
  if (fcur == 0.0) return xcur;
  return std::signbit(fcur) == std::signbit(want) ? xcur : xblk;
}

}  // namespace kinoreach::dopri
