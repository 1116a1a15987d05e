// kinoreach._core, the part for whole reach-avoid sets: the candidate columns of X and
// their active candidate on many points in one call (columns.hpp), for the boundary
// table, the kink search and condition (21) of kinoreach.reachavoid.
//
// As in bindings.cpp: every precondition is checked first and raised as InvalidInput
// (message, field), the outputs are allocated with the GIL held, the loops run without it.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

#include "kinoreach/closed_form.hpp"
#include "kinoreach/columns.hpp"
#include "kinoreach/condition.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/path_dynamics.hpp"
#include "kinoreach/roots.hpp"
#include "kinoreach/slopes.hpp"
#include "kinoreach/tolerances.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using kinoreach::ClosedFormSet;
using kinoreach::InvalidInput;
using kinoreach::SetColumns;
using kinoreach::Side;

using In = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using InIdx = nb::ndarray<const std::int64_t, nb::c_contig, nb::device::cpu>;
using Out = nb::ndarray<nb::numpy, double>;
using OutIdx = nb::ndarray<nb::numpy, std::int64_t>;
using OutFlag = nb::ndarray<nb::numpy, std::uint8_t>;

template <class T, class A>
A owned(std::initializer_list<std::size_t> shape, T*& data) {
  std::size_t n = 1;
  for (std::size_t d : shape) n *= d;
  data = new T[n ? n : 1];
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
  return A(data, shape, owner);
}

Out new_array(std::initializer_list<std::size_t> shape, double*& data) {
  return owned<double, Out>(shape, data);
}

OutIdx new_index(std::initializer_list<std::size_t> shape, std::int64_t*& data) {
  return owned<std::int64_t, OutIdx>(shape, data);
}

/// s: a non-empty 1-d array of finite points in the cache's range.
std::size_t points(const SetColumns& c, const In& s) {
  KINOREACH_REQUIRE(s.ndim() == 1, "s",
                    "expected a 1-d array, got " + std::to_string(s.ndim()) + " dimensions");
  const std::size_t n = s.shape(0);
  KINOREACH_REQUIRE(n > 0, "s", "expected at least one value, got an empty array");
  kinoreach::require_finite(s.data(), n, "s");
  c.xset().dyn().check_points(s.data(), n, "s");
  return n;
}

/// Column indices (one per point) in [0, limit).
void check_index(const InIdx& k, std::size_t n, std::size_t limit, const char* field) {
  KINOREACH_REQUIRE(k.ndim() == 1 && k.shape(0) == n, field,
                    "expected " + std::to_string(n) + " indices (one per s)");
  for (std::size_t i = 0; i < n; ++i) {
    const std::int64_t v = k.data()[i];
    KINOREACH_REQUIRE(v >= 0 && static_cast<std::size_t>(v) < limit, field,
                      "expected indices in [0, " + std::to_string(limit) + "), got " +
                          std::to_string(v) + " at index " + std::to_string(i));
  }
}

bool upper_side(const std::string& side) {
  if (side == "upper") return true;
  if (side == "lower") return false;
  throw InvalidInput("side", "expected 'upper' or 'lower', got '" + side + "'");
}

SetColumns make_columns(const ClosedFormSet& x, const In& v_blocks) {
  KINOREACH_REQUIRE(v_blocks.ndim() == 1, "v_blocks", "expected a 1-d array");
  return SetColumns(x, std::vector<double>(v_blocks.data(), v_blocks.data() + v_blocks.shape(0)));
}

/// The boundary table at the points s in one call: the stacked cache values, every
/// candidate column, C_l², C_u² and the active columns.
nb::dict table(const SetColumns& c, const In& s) {
  const std::size_t n = points(c, s);
  const kinoreach::PathDynamics& dyn = c.xset().dyn();
  const std::size_t w = dyn.width(), ku = c.n_upper(), kl = c.n_lower();
  double *val, *up, *lo, *lo_sq, *up_sq;
  std::int64_t *act_up, *act_lo;
  Out V = new_array({n, w}, val);
  Out U = new_array({n, ku}, up), L = new_array({n, kl}, lo);
  Out LS = new_array({n}, lo_sq), US = new_array({n}, up_sq);
  OutIdx AU = new_index({n}, act_up), AL = new_index({n}, act_lo);
  {
    nb::gil_scoped_release release;
    SetColumns::Work work(c);
    for (std::size_t i = 0; i < n; ++i) {
      const double si = s.data()[i];
      dyn.values(si, Side::right, 0, w, val + i * w);
      c.at_values(si, val + i * w, work);
      double* ui = up + i * ku;
      double* li = lo + i * kl;
      c.columns(work, ui, li);
      const std::size_t a = kinoreach::first_min(ui, ku), b = kinoreach::first_max(li, kl);
      up_sq[i] = ui[a];
      lo_sq[i] = li[b];
      act_up[i] = static_cast<std::int64_t>(a);
      act_lo[i] = static_cast<std::int64_t>(b);
    }
  }
  nb::dict out;
  out["values"] = V;
  out["upper"] = U;
  out["lower"] = L;
  out["lo_sq"] = LS;
  out["up_sq"] = US;
  out["active_upper"] = AU;
  out["active_lower"] = AL;
  return out;
}

Out side_columns(const SetColumns& c, const In& s, const std::string& side) {
  const bool upper = upper_side(side);
  const std::size_t n = points(c, s), ku = c.n_upper(), kl = c.n_lower();
  const std::size_t k = upper ? ku : kl;
  double* out;
  Out res = new_array({n, k}, out);
  nb::gil_scoped_release release;
  SetColumns::Work work(c);
  std::vector<double> up(ku), lo(kl);
  for (std::size_t i = 0; i < n; ++i) {
    c.at(s.data()[i], Side::right, work);
    c.columns(work, up.data(), lo.data());
    const std::vector<double>& src = upper ? up : lo;
    std::copy(src.begin(), src.end(), out + i * k);
  }
  return res;
}

OutIdx active(const SetColumns& c, const In& s, const std::string& side) {
  const bool upper = upper_side(side);
  const std::size_t n = points(c, s), ku = c.n_upper(), kl = c.n_lower();
  std::int64_t* out;
  OutIdx res = new_index({n}, out);
  nb::gil_scoped_release release;
  SetColumns::Work work(c);
  std::vector<double> up(ku), lo(kl);
  for (std::size_t i = 0; i < n; ++i) {
    c.at(s.data()[i], Side::right, work);
    c.columns(work, up.data(), lo.data());
    out[i] = static_cast<std::int64_t>(upper ? kinoreach::first_min(up.data(), ku)
                                             : kinoreach::first_max(lo.data(), kl));
  }
  return res;
}

Out pair_difference(const SetColumns& c, const In& s, const InIdx& ka, const InIdx& kb) {
  const std::size_t n = points(c, s), pairs = c.n_rows() * c.n_rows();
  check_index(ka, n, pairs, "ka");
  check_index(kb, n, pairs, "kb");
  double* out;
  Out res = new_array({n}, out);
  nb::gil_scoped_release release;
  SetColumns::Work work(c);
  for (std::size_t i = 0; i < n; ++i) {
    c.at(s.data()[i], Side::right, work);
    out[i] = c.pair_value(work, static_cast<std::size_t>(ka.data()[i])) -
             c.pair_value(work, static_cast<std::size_t>(kb.data()[i]));
  }
  return res;
}

Out row_inertia(const SetColumns& c, const In& s, const InIdx& rows) {
  const std::size_t n = points(c, s);
  check_index(rows, n, c.n_rows(), "rows");
  double* out;
  Out res = new_array({n}, out);
  nb::gil_scoped_release release;
  SetColumns::Work work(c);
  for (std::size_t i = 0; i < n; ++i) {
    c.at(s.data()[i], Side::right, work);
    out[i] = c.row_inertia(work, static_cast<std::size_t>(rows.data()[i]));
  }
  return res;
}

Side direction_of(const std::string& direction) {
  if (direction == "right") return Side::right;
  if (direction == "left") return Side::left;
  throw InvalidInput("direction", "expected 'right' or 'left', got '" + direction + "'");
}

Out condition_known(const SetColumns& c, const In& s, const InIdx& cand, const std::string& side,
                    const std::string& direction) {
  const bool upper = upper_side(side);
  const Side dir = direction_of(direction);
  const std::size_t n = points(c, s);
  // V^u: torque pairs; V^l: the column "rest" only
  check_index(cand, n, upper ? c.n_rows() * c.n_rows() : 1, "cand");
  double* out;
  Out res = new_array({n}, out);
  nb::gil_scoped_release release;
  kinoreach::ConditionWork work(c);
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = kinoreach::condition_known(c, work, upper, s.data()[i],
                                        static_cast<std::size_t>(cand.data()[i]), dir);
  }
  return res;
}

OutFlag zero_rows(const SetColumns& c, const In& s) {
  const std::size_t n = points(c, s), k = c.n_rows();
  std::uint8_t* out;
  OutFlag res = owned<std::uint8_t, OutFlag>({n, k}, out);
  nb::gil_scoped_release release;
  SetColumns::Work work(c);
  for (std::size_t i = 0; i < n; ++i) {
    c.at(s.data()[i], Side::right, work);
    kinoreach::zero_rows(c, work, out + i * k);
  }
  return res;
}

/// (C_l², C_u²) at s from the cache's panel on the side `direction` (ClosedFormSet::bounds_sq:
/// the rows' envelope (7) and the tightest joint velocity limits).
std::pair<Out, Out> bounds_sq(const SetColumns& c, const In& s, const std::string& direction) {
  const Side dir = direction_of(direction);
  const std::size_t n = points(c, s);
  double *lo, *up;
  Out LO = new_array({n}, lo), UP = new_array({n}, up);
  {
    nb::gil_scoped_release release;
    const ClosedFormSet& x = c.xset();
    ClosedFormSet::Point p(x);
    for (std::size_t i = 0; i < n; ++i) {
      x.at(s.data()[i], x.dyn().panel(s.data()[i], dir), p);
      x.bounds_sq(p, lo[i], up[i]);
    }
  }
  return std::make_pair(LO, UP);
}

/// Throws unless s ± 2 SLOPE_STEP (the points of the one-sided differences) is in range.
void check_ahead(const SetColumns& c, const In& s, std::size_t n, Side dir) {
  const double h = dir == Side::right ? kinoreach::tol::SLOPE_STEP : -kinoreach::tol::SLOPE_STEP;
  std::vector<double> ahead(n);
  for (std::size_t i = 0; i < n; ++i) ahead[i] = s.data()[i] + 2.0 * h;
  c.xset().dyn().check_points(ahead.data(), n, "s");
}

/// (C, one-sided dC/ds) of one side at s (slopes.hpp); s ± 2 SLOPE_STEP in the range.
std::pair<Out, Out> boundary_slopes(const SetColumns& c, const In& s, const std::string& side,
                                    const std::string& direction) {
  const bool upper = upper_side(side);
  const Side dir = direction_of(direction);
  const std::size_t n = points(c, s);
  check_ahead(c, s, n, dir);
  double *val, *sl;
  Out V = new_array({n}, val), SL = new_array({n}, sl);
  {
    nb::gil_scoped_release release;
    kinoreach::SlopeWork work(c);
    for (std::size_t i = 0; i < n; ++i) {
      kinoreach::boundary_slope(c, work, upper, s.data()[i], dir, val[i], sl[i]);
    }
  }
  return std::make_pair(V, SL);
}

Out condition_general(const SetColumns& c, const In& s, const std::string& side,
                      const std::string& direction) {
  const bool upper = upper_side(side);
  const Side dir = direction_of(direction);
  const std::size_t n = points(c, s);
  check_ahead(c, s, n, dir);
  double* out;
  Out res = new_array({n}, out);
  nb::gil_scoped_release release;
  kinoreach::SlopeWork work(c);
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = kinoreach::condition_s(c, work, upper, s.data()[i], dir);
  }
  return res;
}

Out condition_curve(const SetColumns& c, const In& s, const In& x2, const In& m,
                    const std::string& side) {
  const bool upper = upper_side(side);
  const std::size_t n = points(c, s);
  KINOREACH_REQUIRE(x2.ndim() == 1 && x2.shape(0) == n, "x2", "expected one value per s");
  KINOREACH_REQUIRE(m.ndim() == 1 && m.shape(0) == n, "m", "expected one value per s");
  double* out;
  Out res = new_array({n}, out);
  nb::gil_scoped_release release;
  ClosedFormSet::Point p(c.xset());
  for (std::size_t i = 0; i < n; ++i) {
    out[i] = kinoreach::condition_with(c, p, upper, s.data()[i], x2.data()[i], m.data()[i]);
  }
  return res;
}

/// The brackets [a_k, b_k] with their end values: n of each, a and b in the cache's range.
std::size_t brackets(const SetColumns& c, const In& a, const In& b, const In& fa, const In& fb,
                     double xtol) {
  const std::size_t n = points(c, a);
  KINOREACH_REQUIRE(b.ndim() == 1 && b.shape(0) == n, "b", "expected one value per bracket");
  KINOREACH_REQUIRE(fa.ndim() == 1 && fa.shape(0) == n, "fa", "expected one value per bracket");
  KINOREACH_REQUIRE(fb.ndim() == 1 && fb.shape(0) == n, "fb", "expected one value per bracket");
  kinoreach::require_finite(b.data(), n, "b");
  c.xset().dyn().check_points(b.data(), n, "b");
  KINOREACH_REQUIRE(std::isfinite(xtol) && xtol > 0.0, "xtol",
                    "must be finite and > 0, got " + kinoreach::repr(xtol));
  return n;
}

/// Roots of f_k in each bracket (kinoreach.roots.illinois), the GIL released.
template <class Make>
Out roots_of(std::size_t n, const In& a, const In& b, const In& fa, const In& fb, double xtol,
             Make make) {
  double* out;
  Out res = new_array({n}, out);
  nb::gil_scoped_release release;
  for (std::size_t k = 0; k < n; ++k) {
    out[k] = kinoreach::illinois(make(k), a.data()[k], b.data()[k], fa.data()[k],
                                 fb.data()[k], xtol);
  }
  return res;
}

Out pair_difference_roots(const SetColumns& c, const In& a, const In& b, const In& fa,
                          const In& fb, const InIdx& ka, const InIdx& kb, double xtol) {
  const std::size_t n = brackets(c, a, b, fa, fb, xtol), pairs = c.n_rows() * c.n_rows();
  check_index(ka, n, pairs, "ka");
  check_index(kb, n, pairs, "kb");
  SetColumns::Work work(c);
  return roots_of(n, a, b, fa, fb, xtol, [&](std::size_t k) {
    const auto i = static_cast<std::size_t>(ka.data()[k]);
    const auto j = static_cast<std::size_t>(kb.data()[k]);
    return [&c, &work, i, j](double s) {
      c.at(s, Side::right, work);
      return c.pair_value(work, i) - c.pair_value(work, j);
    };
  });
}

Out row_inertia_roots(const SetColumns& c, const In& a, const In& b, const In& fa,
                      const In& fb, const InIdx& rows, double xtol) {
  const std::size_t n = brackets(c, a, b, fa, fb, xtol);
  check_index(rows, n, c.n_rows(), "rows");
  SetColumns::Work work(c);
  return roots_of(n, a, b, fa, fb, xtol, [&](std::size_t k) {
    const auto r = static_cast<std::size_t>(rows.data()[k]);
    return [&c, &work, r](double s) {
      c.at(s, Side::right, work);
      return c.row_inertia(work, r);
    };
  });
}

Out condition_roots(const SetColumns& c, const In& a, const In& b, const In& fa, const In& fb,
                    const InIdx& cand, const std::string& side, double big, double xtol) {
  const bool upper = upper_side(side);
  const std::size_t n = brackets(c, a, b, fa, fb, xtol);
  check_index(cand, n, upper ? c.n_rows() * c.n_rows() : 1, "cand");
  KINOREACH_REQUIRE(std::isfinite(big) && big > 0.0, "big",
                    "must be finite and > 0, got " + kinoreach::repr(big));
  kinoreach::ConditionWork work(c);
  return roots_of(n, a, b, fa, fb, xtol, [&](std::size_t k) {
    const auto kk = static_cast<std::size_t>(cand.data()[k]);
    return [&c, &work, upper, kk, big](double s) {
      // ±inf (unbounded stretches) would stall the secant: clipped to a finite proxy
      const double S = kinoreach::condition_known(c, work, upper, s, kk, Side::right);
      return kinoreach::roots::np_min(kinoreach::roots::np_max(S, -10.0 * big), 10.0 * big);
    };
  });
}

}  // namespace

void kinoreach_bind_sets(nb::module_& m) {
  // the copies of kinoreach.tolerances and kinoreach._util.roots these kernels use
  // (tests/engine compares them)
  m.attr("TIE_RTOL") = kinoreach::tol::TIE_RTOL;
  m.attr("TIE_FLOOR") = kinoreach::tol::TIE_FLOOR;
  m.attr("SLOPE_SPREAD_RTOL") = kinoreach::tol::SLOPE_SPREAD_RTOL;
  m.attr("ROOT_SLOW_ITERATIONS") = kinoreach::roots::kSlowIterations;
  m.attr("ROOT_SLOW_TIMES") = kinoreach::roots::kSlowTimes;
  nb::class_<SetColumns>(m, "SetColumns",
                         "The candidate columns of X on a closed-form set (columns.hpp).")
      .def(nb::new_(&make_columns), "xset"_a, "v_blocks"_a)
      .def_prop_ro("n_upper", &SetColumns::n_upper)
      .def_prop_ro("n_rows", &SetColumns::n_rows)
      .def("table", &table, "s"_a,
           "The boundary table at s: a dict of values, derivatives, upper, lower, lo_sq, "
           "up_sq, active_upper, active_lower.")
      .def("columns", &side_columns, "s"_a, "side"_a,
           "The candidate columns of one side ('upper', 'lower') at s.")
      .def("active", &active, "s"_a, "side"_a,
           "Index of the active candidate of C_u (argmin) or C_l (argmax) at s.")
      .def("pair_difference", &pair_difference, "s"_a, "ka"_a, "kb"_a,
           "Pair candidate ka minus pair candidate kb at each s (torque_pair_candidates).")
      .def("row_inertia", &row_inertia, "s"_a, "rows"_a, "M of row rows[i] at s[i].")
      .def("condition_known", &condition_known, "s"_a, "cand"_a, "side"_a, "direction"_a,
           "S of condition (21) on V^u (pair cand) or V^l (cand 0) at s (condition.hpp).")
      .def("pair_difference_roots", &pair_difference_roots, "a"_a, "b"_a, "fa"_a, "fb"_a,
           "ka"_a, "kb"_a, "xtol"_a,
           "Where pair candidate ka crosses pair candidate kb in each bracket (roots.hpp).")
      .def("row_inertia_roots", &row_inertia_roots, "a"_a, "b"_a, "fa"_a, "fb"_a, "rows"_a,
           "xtol"_a, "The zero of M of row rows[k] in each bracket (roots.hpp).")
      .def("condition_roots", &condition_roots, "a"_a, "b"_a, "fa"_a, "fb"_a, "cand"_a,
           "side"_a, "big"_a, "xtol"_a,
           "The roots of S (condition_known, clipped to ±10 big) in each bracket.")
      .def("bounds_sq", &bounds_sq, "s"_a, "direction"_a = "right",
           "(C_l², C_u²) at s, each (n,), from the panel on the side direction.")
      .def("boundary_slopes", &boundary_slopes, "s"_a, "side"_a, "direction"_a = "right",
           "(C, one-sided dC/ds) of C_u ('upper') or C_l at s (slopes.hpp).")
      .def("condition_s", &condition_general, "s"_a, "side"_a, "direction"_a = "right",
           "S of condition (21) at (s, C(s)) with C's one-sided slope (slopes.hpp).")
      .def("condition_curve", &condition_curve, "s"_a, "x2"_a, "m"_a, "side"_a,
           "S with the curve x2 of slope m in place of C at s (slopes.hpp).")
      .def("zero_rows", &zero_rows, "s"_a,
           "Zero-inertia flags of the K rows at s, (n, K) (1: zero inertia).");
}
