#include "kinoreach/extreme.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>

#include "kinoreach/errors.hpp"
#include "kinoreach/tolerances.hpp"

namespace kinoreach {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// the constants of kinoreach.flow.backward and kinoreach.flow._exact
/// relative steps (times max(1, |s|)) of the probe left of a switch, smallest first
constexpr double kModeProbeSteps[] = {1e-12, 1e-11, 1e-10, 1e-9, 1e-8};
/// the frozen rows are no longer the active ones where their margin is below
/// −SWITCH_RTOL |D_kD|: relative to the accelerations alone, as the problem's scale is
/// arbitrary (an absolute floor hides every switch among accelerations of ~SWITCH_RTOL,
/// joint acceleration limits of 1e-9 and less, and Z_u rises above the true set)
constexpr double kSwitchRtol = 1e-9;
/// y is outside X where it exceeds C_u² (or falls below C_l²) by EXIT_RTOL · C_u²
constexpr double kExitRtol = 1e-10;
/// Brent's tolerance on the s of an exit or switch
constexpr double kJumpXtol = 1e-14;
/// a start within this fraction of C_u² (C_l²) is on V^u (V^l)
constexpr double kOnBoundaryRtol = 1e-12;
/// a switch less than this before the segment's start made no progress
constexpr double kNoProgress = 1e-12;
/// the span of the trajectory that leaves X at its start (relative to max(1, |s|))
constexpr double kLeaveSpan = 1e-9;
/// interior points of a step where X is checked (fractions of the step)
constexpr double kInterior[] = {0.25, 0.5, 0.75};

/// u = D + λ(A − D) (10), exact at λ = 0 and λ = 1 (kinoreach.xset.blend.blend).
double blend(double lam, double d, double a) {
  return lam == 0.0 ? d : lam == 1.0 ? a : d + lam * (a - d);
}

enum Event { kUpper = 0, kLower = 1, kSwitch = 2, kNone = 3 };

std::string fmt(const char* format, double a, double b = 0.0, double c = 0.0) {
  char buf[256];
  std::snprintf(buf, sizeof buf, format, a, b, c);
  return buf;
}

/// The rows attaining D and A on a segment, or none (the max/min formula throughout).
struct Mode {
  bool frozen = false;
  std::size_t kD = 0, kA = 0;
};

class Backward {
 public:
  Backward(const ClosedFormSet& x, double s0, double lam, double s_stop,
           const ExtremeOptions& opt, const std::vector<double>& grid,
           const std::vector<double>& grid_lo_sq, const std::vector<double>& grid_up_sq,
           std::vector<double> tangents, const std::function<void()>& poll)
      : x_(x), dyn_(x.dyn()), s0_(s0), lam_(lam), s_stop_(s_stop), opt_(opt), grid_(grid),
        grid_lo_sq_(grid_lo_sq), grid_up_sq_(grid_up_sq), tangents_(std::move(tangents)), poll_(poll), p_(x), q_(x), rhs_{this},
        stepper_(rhs_, opt.tol), groups_(x.n_groups()), m_old_(groups_ * x.nv()),
        m_new_(groups_ * x.nv()) {
    std::sort(tangents_.begin(), tangents_.end());
  }

  Extreme run(double y0);

 private:
  struct Rhs {
    Backward* b;
    double operator()(double s, double y) { return b->rhs(s, y); }
  };
  struct Found {
    Event kind = kNone;
    double s = kNaN, inside = kNaN;  // the event and the checked point right of it
  };

  // ---------------------------------------------------------------- the flow
  /// dy/ds = 2u (10) at (s, y) on the current panel and mode.
  double rhs(double s, double y) {
    x_.at(s, panel_, p_);
    double u = kNaN;
    if (mode_.frozen) {
      double d = kNaN, a = kNaN, other;
      if (lam_ < 1.0) x_.row_candidates(p_, mode_.kD, y, d, other);
      if (lam_ > 0.0) x_.row_candidates(p_, mode_.kA, y, other, a);
      u = blend(lam_, d, a);
    }
    if (!std::isfinite(u)) {  // unfrozen, or a frozen row lost its inertia here
      x_.candidates(p_, y);
      u = blend(lam_, max_d(p_), min_a(p_));
    }
    if (!std::isfinite(u)) {
      throw IntegrationFailure(fmt("non-finite acceleration at s = %.9g, sd^2 = %.6g", s, y));
    }
    return 2.0 * u;
  }

  static double max_d(const ClosedFormSet::Point& p) {
    return *std::max_element(p.D.begin(), p.D.end());
  }
  static double min_a(const ClosedFormSet::Point& p) {
    return *std::min_element(p.A.begin(), p.A.end());
  }

  /// The margin of the frozen rows over the others (>= 0 while they are the active ones)
  /// from the candidates in p: nan where it is undefined (inf − inf).
  double raw_margin(const ClosedFormSet::Point& p) const {
    const std::size_t K = x_.n_rows(), kD = mode_.kD, kA = mode_.kA;
    double g = kInf;
    if (lam_ < 1.0 && K > 1) {
      double best = -kInf;
      for (std::size_t i = 0; i < K; ++i) {
        if (i != kD) best = std::max(best, p.D[i]);
      }
      g = p.D[kD] - best;
    }
    if (lam_ > 0.0 && K > 1) {
      double best = kInf;
      for (std::size_t i = 0; i < K; ++i) {
        if (i != kA) best = std::min(best, p.A[i]);
      }
      const double ga = best - p.A[kA];
      g = (std::isnan(g) || std::isnan(ga)) ? kNaN : std::min(g, ga);
    }
    return g;
  }

  /// flow._exact.lost_active: the frozen rows are not the active ones beyond SWITCH_RTOL.
  bool lost(const ClosedFormSet::Point& p) const {
    const double d = p.D[mode_.kD];
    return !(raw_margin(p) >= -kSwitchRtol * (std::isfinite(d) ? std::fabs(d) : 0.0));
  }

  /// flow._exact.switch_margin: the switch event's function (±1 where not finite).
  double margin(const ClosedFormSet::Point& p) const {
    const double g = raw_margin(p);
    return std::isfinite(g) ? g : (g > 0.0 ? 1.0 : -1.0);
  }

  /// The candidates at (s, y) into q_ (from the panel right of s, as the reference's
  /// point evaluations take it).
  void candidates_at(double s, double y) {
    x_.at(s, dyn_.panel(std::max(s, dyn_.s_lo()), Side::right), q_);
    x_.candidates(q_, y);
  }

  /// Whether the best two candidates (largest for sign −1, smallest for +1) differ by
  /// more than MODE_TIE_RTOL of their size (flow.backward._separated).
  static bool separated(const std::vector<double>& v, bool used, double sign) {
    if (!used || v.size() < 2) return true;
    double a = kInf, b = kInf;  // the two smallest of sign · v
    for (double e : v) {
      const double t = sign * e;
      if (t < a) {
        b = a;
        a = t;
      } else if (t < b) {
        b = t;
      }
    }
    a *= sign;
    b *= sign;
    if (!(std::isfinite(a) && std::isfinite(b))) return a != b;
    return std::fabs(b - a) > tol::MODE_TIE_RTOL * (std::fabs(a) + std::fabs(b));
  }

  /// The rows attaining D and A just left of (s, y), where the trajectory goes next: the
  /// probe goes left by the smallest of MODE_PROBE_STEPS that separates the leading
  /// candidates (flow.backward._mode).
  Mode find_mode(double s, double y) {
    candidates_at(s, y);
    const double u = blend(lam_, max_d(q_), min_a(q_));
    for (double rel : kModeProbeSteps) {
      const double delta = rel * std::max(1.0, std::fabs(s));
      candidates_at(s - delta, y - delta * 2.0 * u);
      if (separated(q_.D, lam_ < 1.0, -1.0) && separated(q_.A, lam_ > 0.0, 1.0)) break;
    }
    Mode m;
    m.frozen = true;
    m.kD = static_cast<std::size_t>(std::max_element(q_.D.begin(), q_.D.end()) - q_.D.begin());
    m.kA = static_cast<std::size_t>(std::min_element(q_.A.begin(), q_.A.end()) - q_.A.begin());
    return m;
  }

  // ---------------------------------------------------------------- the boundary
  /// C² of one side at s from panel k.
  double bound_sq(Event side, double s, std::size_t k) {
    double lo, up;
    x_.at(s, k, q_);
    x_.bounds_sq(q_, lo, up);
    return side == kUpper ? up : lo;
  }

  /// d(C²)/ds / 2 = C dC/ds of one side from the left of s (a second-order one-sided
  /// difference of SLOPE_STEP, from the panels left of each point).
  double half_slope_left(Event side, double s) {
    const double h = std::min(tol::SLOPE_STEP, 0.5 * (s - dyn_.s_lo()));
    if (!(h > 0.0)) return 0.0;
    double f[3];
    for (int i = 0; i < 3; ++i) {
      const double si = s - i * h;
      f[i] = bound_sq(side, si, dyn_.panel(si, Side::left));
    }
    return 0.5 * (-3.0 * f[0] + 4.0 * f[1] - f[2]) / (-2.0 * h);
  }

  /// flow.backward._leaves_at_start: on V^u (V^l) with the flow leaving X going left.
  Event leaves_at_start(double s, double y) {
    const std::size_t k = dyn_.panel(s, Side::right);
    double lo, up;
    x_.at(s, k, q_);
    x_.bounds_sq(q_, lo, up);
    x_.candidates(q_, y);
    const double u = blend(lam_, max_d(q_), min_a(q_));
    if (std::isfinite(up) && y >= up * (1.0 - kOnBoundaryRtol)) {
      if (u < half_slope_left(kUpper, s)) return kUpper;
    }
    if (y <= lo * (1.0 + kOnBoundaryRtol) + 1e-300) {
      if (u > half_slope_left(kLower, s)) return kLower;
    }
    return kNone;
  }

  // ---------------------------------------------------------------- the checks
  /// The event function of `kind` at s on the step's dense output.
  double event_fn(Event kind, const dopri::DenseStep& d, double s) {
    const double y = d(s);
    x_.at(s, panel_, q_);
    if (kind == kSwitch) {
      x_.candidates(q_, y);
      return margin(q_);
    }
    double lo, up;
    x_.bounds_sq(q_, lo, up);
    return y - (kind == kUpper ? up : lo);
  }

  /// The event's root between `out` (where it was flagged) and `inside` (the checked
  /// point right of it), or `inside` where the function has the same sign there (the
  /// event holds within its tolerance from there on).
  double refine(Event kind, const dopri::DenseStep& d, double out, double inside) {
    auto fn = [&](double s) { return event_fn(kind, d, s); };
    const double fa = fn(out), fb = fn(inside);
    if (fb == 0.0 || !(fa * fb < 0.0)) return inside;
    return dopri::brent(fn, out, inside, fa, fb, kJumpXtol);
  }

  /// The inertia of every row group at s on the current panel (the Point's values).
  void inertia_at(double s, std::vector<double>& out) {
    x_.at(s, panel_, q_);
    for (std::size_t g = 0; g < groups_; ++g) {
      for (std::size_t j = 0; j < x_.nv(); ++j) out[g * x_.nv() + j] = x_.inertia(q_, g, j);
    }
  }

  /// The points of the step (s_new, s_old] to check, descending: three interior points,
  /// the grid's and the tangents inside it, the zeros of each group's inertia, s_new.
  void check_points(double s_old, double s_new) {
    pts_.clear();
    for (double frac : kInterior) pts_.push_back(s_old + frac * (s_new - s_old));
    for (const std::vector<double>* v : {&grid_, static_cast<const std::vector<double>*>(&tangents_)}) {
      auto lo = std::upper_bound(v->begin(), v->end(), s_new);
      auto hi = std::lower_bound(v->begin(), v->end(), s_old);
      pts_.insert(pts_.end(), lo, hi < lo ? lo : hi);
    }
    inertia_at(s_old, m_old_);
    inertia_at(s_new, m_new_);
    for (std::size_t g = 0; g < groups_; ++g) {
      for (std::size_t j = 0; j < x_.nv(); ++j) {
        const double a = m_new_[g * x_.nv() + j], b = m_old_[g * x_.nv() + j];
        if (!(a * b < 0.0)) continue;
        const std::size_t col = x_.inertia_column(g, j);
        auto fn = [&](double s) {
          double v;
          dyn_.values_in(panel_, s, col, col + 1, &v);
          return v;
        };
        pts_.push_back(dopri::brent(fn, s_new, s_old, a, b, kJumpXtol));
      }
    }
    pts_.push_back(s_new);
    std::sort(pts_.begin(), pts_.end(), [](double a, double b) { return a > b; });
    pts_.erase(std::unique(pts_.begin(), pts_.end()), pts_.end());
  }

  /// C_l², C_u² at p from the boundary table if p is one of its points (the reference's
  /// grid check reads the same table), else false.
  bool tabled_bounds(double p, double& lo, double& up) const {
    if (grid_up_sq_.empty()) return false;
    const auto it = std::lower_bound(grid_.begin(), grid_.end(), p);
    if (it == grid_.end() || *it != p) return false;
    const auto k = static_cast<std::size_t>(it - grid_.begin());
    lo = grid_lo_sq_[k];
    up = grid_up_sq_[k];
    return true;
  }

  /// The first event of the step going left: y outside X (beyond EXIT_RTOL · C_u²) or,
  /// on a frozen segment, the frozen rows no longer the active ones; refined on the dense
  /// output (the largest root where several are flagged at one point).
  Found scan(const dopri::DenseStep& d, double s_old, double s_new) {
    check_points(s_old, s_new);
    double inside = s_old;
    for (double p : pts_) {
      if (!(p < s_old && p >= s_new)) continue;
      const double y = d(p);
      double lo, up;
      const bool tabled = tabled_bounds(p, lo, up);
      if (!tabled || mode_.frozen) x_.at(p, panel_, q_);
      if (!tabled) x_.bounds_sq(q_, lo, up);
      const double tol = kExitRtol * (std::isfinite(up) ? std::fabs(up) : 1.0) + 1e-300;
      bool flag[3] = {y > up + tol, y < lo - tol, false};
      if (mode_.frozen) {
        x_.candidates(q_, y);
        flag[kSwitch] = lost(q_);
      }
      if (flag[0] || flag[1] || flag[2]) {
        Found f;
        f.inside = inside;
        for (int e = 0; e < 3; ++e) {
          if (!flag[e]) continue;
          const double r = refine(static_cast<Event>(e), d, p, inside);
          if (f.kind == kNone || r > f.s) {
            f.kind = static_cast<Event>(e);
            f.s = r;
          }
        }
        return f;
      }
      inside = p;
    }
    return Found{};
  }

  /// An exit at the switch point s_sw (a switch into a dip of C_u), refined towards the
  /// checked point `inside` right of it; kNone if y is inside X there.
  Found exit_at(const dopri::DenseStep& d, double s_sw, double inside) {
    const double y = d(s_sw);
    x_.at(s_sw, panel_, q_);
    double lo, up;
    x_.bounds_sq(q_, lo, up);
    const double tol = kExitRtol * (std::isfinite(up) ? std::fabs(up) : 1.0) + 1e-300;
    Found f;
    if (y > up + tol) f.kind = kUpper;
    else if (y < lo - tol) f.kind = kLower;
    if (f.kind != kNone) f.s = refine(f.kind, d, s_sw, inside);
    return f;
  }

  // ---------------------------------------------------------------- bookkeeping
  double lower_bound_of_panel() const {
    return panel_ > 0 ? std::max(dyn_.start(panel_), s_stop_) : s_stop_;
  }

  /// Restart the integrator at (s, y) (a new segment): the panel left of s, f, a first step.
  void restart(double s, double y) {
    while (panel_ > 0 && !(dyn_.start(panel_) < s)) --panel_;
    stepper_.start(s, y, rhs(s, y), lower_bound_of_panel());
  }

  void record_step(const dopri::DenseStep& d, double s_end, double y_end, double dy_end) {
    out_.s_old.push_back(d.s_old);
    out_.h.push_back(d.h);
    out_.y_old.push_back(d.y_old);
    out_.F.insert(out_.F.end(), d.F, d.F + dopri::kDensePower);
    out_.s.push_back(s_end);
    out_.y.push_back(y_end);
    out_.dy.push_back(dy_end);
  }

  std::string stall_message(double s_seg, double s, double y) {
    x_.at(s, panel_, q_);
    std::size_t m = 0;
    double m_max = 0.0;
    for (std::size_t j = 0; j < x_.nv(); ++j) {
      m_max = std::max(m_max, std::fabs(q_.v.M[j]));
      if (std::fabs(q_.v.M[j]) < std::fabs(q_.v.M[m])) m = j;
    }
    return fmt("s0: the extreme trajectory from s = %.9g stalled at s = %.12g, sd = %.9g", s0_,
               s, std::sqrt(std::max(y, 0.0))) +
           fmt(" (segment from s = %.9g): the path dynamics are singular there", s_seg) +
           " (|M_" + std::to_string(m) + "| = " + fmt("%.3g, max |M_i| = %.3g); please report "
           "this path", std::fabs(q_.v.M[m]), m_max);
  }

  Extreme leave_at_once(double y0, Event side);

  const ClosedFormSet& x_;
  const PathDynamics& dyn_;
  double s0_, lam_, s_stop_;
  const ExtremeOptions& opt_;
  const std::vector<double>& grid_;
  const std::vector<double>&grid_lo_sq_, &grid_up_sq_;  // empty, or C_l², C_u² at grid_
  std::vector<double> tangents_;
  const std::function<void()>& poll_;
  ClosedFormSet::Point p_, q_;  // the right-hand side's point; the checks' point
  Rhs rhs_;
  dopri::Dop853<Rhs> stepper_;
  std::size_t groups_;
  std::vector<double> m_old_, m_new_, pts_;
  std::size_t panel_ = 0;
  Mode mode_;
  Extreme out_;
};

Extreme Backward::leave_at_once(double y0, Event side) {
  // a dense output over a span of kLeaveSpan with the max/min formula: sd(s0) = sd0
  panel_ = dyn_.panel(s0_, Side::left);
  mode_ = Mode{};
  const double span = kLeaveSpan * std::max(1.0, std::fabs(s0_));
  const double f0 = rhs(s0_, y0);
  out_.s.push_back(s0_);
  out_.y.push_back(y0);
  out_.dy.push_back(f0);
  stepper_.start(s0_, y0, f0, s0_ - span);
  if (stepper_.step(s0_ - span) == dopri::StepResult::accepted) {
    const auto& d = stepper_.dense;
    out_.s_old.push_back(d.s_old);
    out_.h.push_back(d.h);
    out_.y_old.push_back(d.y_old);
    out_.F.insert(out_.F.end(), d.F, d.F + dopri::kDensePower);
  }
  out_.end = side == kUpper ? End::upper : End::lower;
  out_.s_end = s0_;
  out_.y_end = y0;
  out_.n_rhs = stepper_.n_rhs;
  return out_;
}

Extreme Backward::run(double y0) {
  using dopri::StepResult;
  const Event leaving = leaves_at_start(s0_, y0);
  if (leaving != kNone) return leave_at_once(y0, leaving);
  panel_ = dyn_.panel(s0_, Side::left);
  mode_ = find_mode(s0_, y0);
  double seg_start = s0_;
  restart(s0_, y0);
  out_.s.push_back(s0_);
  out_.y.push_back(y0);
  out_.dy.push_back(stepper_.f);
  const End at_stop = s_stop_ <= 0.0 ? End::start : End::stop;
  std::size_t n_steps = 0, segments = 1;
  for (;;) {
    if (++n_steps % opt_.poll_every == 0 && poll_) poll_();
    if (n_steps > opt_.max_steps) {
      throw IntegrationFailure(
          fmt("integration from s = %.9g: more than ", s0_) + std::to_string(opt_.max_steps) +
          fmt(" steps (at s = %.12g, sd = %.9g)", stepper_.s,
              std::sqrt(std::max(stepper_.y, 0.0))));
    }
    const double s_old = stepper_.s;
    if (stepper_.step(lower_bound_of_panel()) == StepResult::too_small) {
      if (!mode_.frozen) {
        throw Stalled(stall_message(seg_start, stepper_.s, stepper_.y));
      }
      mode_ = Mode{};  // a frozen row that is not the active one: the max/min formula
      restart(stepper_.s, stepper_.y);
      continue;
    }
    const dopri::DenseStep d = stepper_.dense;
    const double s_new = stepper_.s, y_new = stepper_.y, f_new = stepper_.f;
    Found ev = scan(d, s_old, s_new);
    if (ev.kind == kSwitch) {
      const Found ex = exit_at(d, ev.s, ev.inside);  // a switch into a dip of C_u
      if (ex.kind != kNone) ev = ex;
    }
    if (ev.kind == kSwitch && ev.s <= s_stop_) ev.kind = kNone;  // a switch at the end
    if (ev.kind == kNone) {
      record_step(d, s_new, y_new, f_new);
      if (!(s_new > s_stop_)) {
        out_.end = at_stop;
        break;
      }
      if (panel_ > 0 && !(dyn_.start(panel_) < s_new)) {  // into the next panel
        --panel_;
        stepper_.f = rhs(s_new, y_new);
      }
      continue;
    }
    const double y_ev = d(ev.s);
    record_step(d, ev.s, y_ev, rhs(ev.s, y_ev));
    if (ev.kind != kSwitch) {
      out_.end = ev.kind == kUpper ? End::upper : End::lower;
      break;
    }
    if (++segments > opt_.max_segments) {
      throw IntegrationFailure(fmt("integration from s = %.9g: more than ", s0_) +
                               std::to_string(opt_.max_segments) +
                               " switches of the active joint");
    }
    // a switch without progress (a tangency, or a tie rounding cannot separate):
    // finish with the max/min formula, whose only cost is smaller steps
    mode_ = ev.s < seg_start - kNoProgress ? find_mode(ev.s, y_ev) : Mode{};
    seg_start = ev.s;
    restart(ev.s, y_ev);
  }
  out_.s_end = out_.s.back();
  out_.y_end = out_.y.back();
  out_.n_rhs = stepper_.n_rhs;
  out_.n_segments = segments;
  return out_;
}

void require_in(double v, double lo, double hi, const char* field, const char* what) {
  KINOREACH_REQUIRE(std::isfinite(v), field, "must be finite, got " + repr(v));
  KINOREACH_REQUIRE(v >= lo && v <= hi, field,
                    std::string(what) + " [" + repr(lo) + ", " + repr(hi) + "], got " + repr(v));
}

}  // namespace

Extreme backward_extreme(const ClosedFormSet& x, double s0, double sd0, double lam,
                         double s_stop, const ExtremeOptions& options,
                         const std::vector<double>& grid, const std::vector<double>& tangents,
                         const std::function<void()>& poll) {
  return backward_extreme(x, s0, sd0, lam, s_stop, options, grid, {}, {}, tangents, poll);
}

Extreme backward_extreme(const ClosedFormSet& x, double s0, double sd0, double lam,
                         double s_stop, const ExtremeOptions& options,
                         const std::vector<double>& grid, const std::vector<double>& grid_lo_sq,
                         const std::vector<double>& grid_up_sq,
                         const std::vector<double>& tangents,
                         const std::function<void()>& poll) {
  const PathDynamics& dyn = x.dyn();
  const double lo = std::max(0.0, dyn.s_lo()), hi = std::min(1.0, dyn.s_hi());
  require_in(s0, lo, hi, "s0", "must lie in the path and the cache's range");
  require_in(s_stop, lo, hi, "s_stop", "must lie in the path and the cache's range");
  KINOREACH_REQUIRE(s_stop < s0, "s_stop",
                    "must be < s0 = " + repr(s0) + " (the trajectory runs backwards), got " +
                        repr(s_stop));
  KINOREACH_REQUIRE(std::isfinite(sd0) && sd0 >= 0.0 && std::isfinite(sd0 * sd0), "sd0",
                    "expected a finite path velocity >= 0, got " + repr(sd0));
  require_in(lam, 0.0, 1.0, "lam", "must lie in");
  const auto& t = options.tol;
  KINOREACH_REQUIRE(std::isfinite(t.rtol) && t.rtol > 0.0, "options.rtol",
                    "must be finite and > 0, got " + repr(t.rtol));
  KINOREACH_REQUIRE(std::isfinite(t.atol) && t.atol > 0.0, "options.atol",
                    "must be finite and > 0, got " + repr(t.atol));
  KINOREACH_REQUIRE(t.max_step > 0.0, "options.max_step",  // inf: unbounded; NaN fails
                    "must be > 0, got " + repr(t.max_step));
  KINOREACH_REQUIRE(options.max_steps > 0, "options.max_steps", "must be > 0, got 0");
  KINOREACH_REQUIRE(options.poll_every > 0, "options.poll_every", "must be > 0, got 0");
  require_finite(grid.data(), grid.size(), "grid");
  for (std::size_t i = 1; i < grid.size(); ++i) {
    KINOREACH_REQUIRE(grid[i - 1] <= grid[i], "grid",
                      "must be ascending, got " + repr(grid[i - 1]) + " before " +
                          repr(grid[i]) + " at index " + std::to_string(i));
  }
  for (const auto& [env, field] : {std::pair{&grid_lo_sq, "grid_lo_sq"},
                                   std::pair{&grid_up_sq, "grid_up_sq"}}) {
    KINOREACH_REQUIRE(env->empty() || env->size() == grid.size(), field,
                      "expected none or one value per grid point (" +
                          std::to_string(grid.size()) + "), got " +
                          std::to_string(env->size()));
    for (std::size_t i = 0; i < env->size(); ++i) {  // C_u² may be inf (no upper bound)
      KINOREACH_REQUIRE(!std::isnan((*env)[i]), field,
                        "must not be NaN, got one at index " + std::to_string(i));
    }
  }
  KINOREACH_REQUIRE(grid_lo_sq.empty() == grid_up_sq.empty(), "grid_up_sq",
                    "give both envelopes or neither");
  require_finite(tangents.data(), tangents.size(), "tangents");
  Backward b(x, s0, lam, s_stop, options, grid, grid_lo_sq, grid_up_sq, tangents, poll);
  return b.run(sd0 * sd0);
}

}  // namespace kinoreach
