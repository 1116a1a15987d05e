// kinoreach._core: the native engine's Python module (nanobind).
//
// Each function is a whole computation on arrays: it checks every precondition first
// (dimensions, sizes, finiteness, ranges) and raises kinoreach._core.InvalidInput
// (a ValueError whose args are (message, field)) before touching the data, allocates its
// outputs, then releases the GIL for the loop. The Python seam kinoreach.engine converts
// InvalidInput into kinoreach.errors.InvalidInputError.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cmath>
#include <cstddef>
#include <exception>
#include <initializer_list>
#include <string>
#include <utility>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "kinoreach/closed_form.hpp"
#include "kinoreach/dopri.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/extreme.hpp"
#include "kinoreach/path_dynamics.hpp"
#include "kinoreach/tolerances.hpp"

namespace nb = nanobind;
using namespace nb::literals;

// the reach-avoid set kernels (bind_sets.cpp)
void kinoreach_bind_sets(nb::module_& m);

namespace {

using kinoreach::InvalidInput;
using kinoreach::PathDynamics;
using kinoreach::Side;

// any shape: dimensions are checked here, so a wrong one raises InvalidInput with its
// field instead of nanobind's generic TypeError
using In = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
using Out = nb::ndarray<nb::numpy, double>;

/// A fresh NumPy array of `shape` owning its buffer (made with the GIL held).
Out new_array(std::initializer_list<std::size_t> shape, double*& data) {
  std::size_t n = 1;
  for (std::size_t d : shape) n *= d;
  data = new double[n ? n : 1];
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  return Out(data, shape, owner);
}

std::size_t vector_size(const In& a, const char* field) {
  KINOREACH_REQUIRE(a.ndim() == 1, field,
                     "expected a 1-d array, got " + std::to_string(a.ndim()) + " dimensions");
  return a.shape(0);
}

/// A 1-d array of points, non-empty and finite (finite and in range for s).
std::size_t points(const In& a, const char* field) {
  const std::size_t n = vector_size(a, field);
  KINOREACH_REQUIRE(n > 0, field, "expected at least one value, got an empty array");
  kinoreach::require_finite(a.data(), n, field);
  return n;
}

std::vector<double> to_vector(const In& a, const char* field) {
  const std::size_t n = vector_size(a, field);
  return std::vector<double>(a.data(), a.data() + n);
}

Side side_of(const std::string& side) {
  if (side == "right") return Side::right;
  if (side == "left") return Side::left;
  throw InvalidInput("side", "expected 'right' or 'left', got '" + side + "'");
}

/// s (finite, in the cache's range) and sd (finite, same size, sd² finite).
std::size_t states(const PathDynamics& dyn, const In& s, const In& sd) {
  const std::size_t n = points(s, "s");
  dyn.check_points(s.data(), n, "s");
  const std::size_t m = points(sd, "sd");
  KINOREACH_REQUIRE(m == n, "sd",
                     "expected " + std::to_string(n) + " values (one per s), got " +
                         std::to_string(m));
  for (std::size_t i = 0; i < n; ++i) {
    KINOREACH_REQUIRE(std::isfinite(sd.data()[i] * sd.data()[i]), "sd",
                       "sd² overflows at " + kinoreach::repr(sd.data()[i]) + " (index " +
                           std::to_string(i) + ")");
  }
  return n;
}

kinoreach::ConstantRows constant_rows(const PathDynamics& dyn, const In& lo, const In& hi,
                                      long n_blocks) {
  KINOREACH_REQUIRE(n_blocks >= 0 && n_blocks <= 64, "n_blocks",
                     "expected 0 ... 64 joint acceleration blocks, got " +
                         std::to_string(n_blocks));
  return kinoreach::ConstantRows(dyn.nv(), static_cast<std::size_t>(n_blocks),
                                 to_vector(lo, "tau_min"), to_vector(hi, "tau_max"));
}

PathDynamics make_dynamics(const In& coef, const In& starts, const In& half,
                           const In& centres, double s_lo, double s_hi) {
  KINOREACH_REQUIRE(coef.ndim() == 3, "cache.coef",
                     "expected a 3-d array (degree + 1, n_panels, 6 nv), got " +
                         std::to_string(coef.ndim()) + " dimensions");
  const std::size_t terms = coef.shape(0), panels = coef.shape(1), width = coef.shape(2);
  KINOREACH_REQUIRE(terms > 0, "cache.coef", "expected at least one coefficient, got none");
  KINOREACH_REQUIRE(vector_size(starts, "cache.starts") == panels, "cache.starts",
                     "expected " + std::to_string(panels) + " values (one per panel), got " +
                         std::to_string(starts.shape(0)));
  std::vector<double> c(coef.data(), coef.data() + terms * panels * width);
  return PathDynamics(std::move(c), to_vector(starts, "cache.starts"),
                      to_vector(half, "cache.half"), to_vector(centres, "cache.centres"),
                      terms - 1, width, s_lo, s_hi);
}

/// A fresh 1-d NumPy array holding a copy of v.
Out from_vector(const std::vector<double>& v) {
  double* data;
  Out res = new_array({v.size()}, data);
  std::copy(v.begin(), v.end(), data);
  return res;
}

const char* end_name(kinoreach::End e) {
  switch (e) {
    case kinoreach::End::upper: return "upper";
    case kinoreach::End::lower: return "lower";
    case kinoreach::End::start: return "start";
    case kinoreach::End::stop: return "stop";
  }
  return "start";
}

/// The poll of a long call (the GIL released): reacquire it for PyErr_CheckSignals only,
/// and abandon the computation when a handler raised (Ctrl-C: KeyboardInterrupt).
void poll_signals() {
  nb::gil_scoped_acquire acquire;
  if (PyErr_CheckSignals() != 0) throw kinoreach::Interrupted();
}

nb::dict backward_extreme(const kinoreach::ClosedFormSet& x, double s0, double sd0, double lam,
                          double s_stop, double rtol, double atol, double max_step,
                          long max_steps, const In& grid, const In& tangents,
                          const In& grid_lo_sq, const In& grid_up_sq) {
  KINOREACH_REQUIRE(max_steps > 0, "options.max_steps",
                    "must be > 0, got " + std::to_string(max_steps));
  kinoreach::ExtremeOptions opt;
  opt.tol = kinoreach::dopri::Tolerances{rtol, atol, max_step};
  opt.max_steps = static_cast<std::size_t>(max_steps);
  const std::vector<double> g = to_vector(grid, "grid"), t = to_vector(tangents, "tangents");
  const std::vector<double> lo = to_vector(grid_lo_sq, "grid_lo_sq"),
                            up = to_vector(grid_up_sq, "grid_up_sq");
  kinoreach::Extreme r;
  try {
    nb::gil_scoped_release release;
    r = kinoreach::backward_extreme(x, s0, sd0, lam, s_stop, opt, g, lo, up, t, poll_signals);
  } catch (const kinoreach::Interrupted&) {
    throw nb::python_error();  // the GIL is held again; the handler's error is set
  }
  const std::size_t n = r.s_old.size();
  double* F;
  Out coef = new_array({n, kinoreach::dopri::kDensePower}, F);
  std::copy(r.F.begin(), r.F.end(), F);
  nb::dict out;
  out["end"] = end_name(r.end);
  out["s_end"] = r.s_end;
  out["y_end"] = r.y_end;
  out["s"] = from_vector(r.s);
  out["y"] = from_vector(r.y);
  out["dy"] = from_vector(r.dy);
  out["s_old"] = from_vector(r.s_old);
  out["h"] = from_vector(r.h);
  out["y_old"] = from_vector(r.y_old);
  out["F"] = coef;
  out["n_rhs"] = r.n_rhs;
  out["n_segments"] = r.n_segments;
  return out;
}

}  // namespace

void bind_control(nb::module_& m);  // bind_control.cpp

NB_MODULE(_core, m) {
  m.doc() = "The compiled engine of kinoreach (use it through kinoreach.engine).";

  // InvalidInput(message, field): a ValueError the seam turns into InvalidInputError
  static PyObject* invalid_input =
      PyErr_NewException("kinoreach._core.InvalidInput", PyExc_ValueError, nullptr);
  m.attr("InvalidInput") = nb::handle(invalid_input);
  nb::register_exception_translator(
      [](const std::exception_ptr& p, void* payload) {
        try {
          std::rethrow_exception(p);
        } catch (const InvalidInput& e) {
          PyObject* args = Py_BuildValue("(ss)", e.what(), e.field().c_str());
          PyErr_SetObject(static_cast<PyObject*>(payload), args);
          Py_XDECREF(args);
        }
      },
      invalid_input);
  // IntegrationFailure: a RuntimeError the seam turns into IntegrationError
  static PyObject* integration_error =
      PyErr_NewException("kinoreach._core.IntegrationError", PyExc_RuntimeError, nullptr);
  m.attr("IntegrationError") = nb::handle(integration_error);
  nb::register_exception_translator(
      [](const std::exception_ptr& p, void* payload) {
        try {
          std::rethrow_exception(p);
        } catch (const kinoreach::IntegrationFailure& e) {
          PyErr_SetString(static_cast<PyObject*>(payload), e.what());
        }
      },
      integration_error);
  // Stalled: an IntegrationError of its own kind (the seam may run the reference instead);
  // registered after IntegrationFailure's translator, so it is tried first
  static PyObject* stalled =
      PyErr_NewException("kinoreach._core.Stalled", integration_error, nullptr);
  m.attr("Stalled") = nb::handle(stalled);
  nb::register_exception_translator(
      [](const std::exception_ptr& p, void* payload) {
        try {
          std::rethrow_exception(p);
        } catch (const kinoreach::Stalled& e) {
          PyErr_SetString(static_cast<PyObject*>(payload), e.what());
        }
      },
      stalled);

  m.attr("ZERO_INERTIA_RTOL") = kinoreach::tol::ZERO_INERTIA_RTOL;
  m.attr("BETA_SAMPLE_RTOL") = kinoreach::tol::BETA_SAMPLE_RTOL;
  m.attr("ALPHA_RTOL") = kinoreach::tol::ALPHA_RTOL;
  m.attr("MODE_TIE_RTOL") = kinoreach::tol::MODE_TIE_RTOL;
  m.attr("SLOPE_STEP") = kinoreach::tol::SLOPE_STEP;

  nb::class_<PathDynamics>(m, "PathDynamics",
                           "The certified dynamics cache's polynomials (path_dynamics.hpp).")
      .def(nb::new_(&make_dynamics), "coef"_a, "starts"_a, "half"_a, "centres"_a, "s_lo"_a,
           "s_hi"_a)
      .def_prop_ro("nv", &PathDynamics::nv)
      .def_prop_ro("degree", &PathDynamics::degree)
      .def_prop_ro("n_panels", &PathDynamics::n_panels)
      .def_prop_ro("s_lo", &PathDynamics::s_lo)
      .def_prop_ro("s_hi", &PathDynamics::s_hi)
      .def(
          "values",
          [](const PathDynamics& dyn, const In& s, const std::string& side) {
            const std::size_t n = points(s, "s");
            dyn.check_points(s.data(), n, "s");
            const Side sd = side_of(side);
            const std::size_t w = dyn.width();
            double* out;
            Out res = new_array({n, w}, out);
            nb::gil_scoped_release release;
            for (std::size_t i = 0; i < n; ++i) dyn.values(s.data()[i], sd, 0, w, out + i * w);
            return res;
          },
          "s"_a, "side"_a = "right", "[q, q', q'', M, C, g] at s, (n, 6 nv).")
      .def(
          "derivatives",
          [](const PathDynamics& dyn, const In& s, const std::string& side) {
            const std::size_t n = points(s, "s");
            dyn.check_points(s.data(), n, "s");
            const Side sd = side_of(side);
            const std::size_t w = 3 * dyn.nv();
            double* out;
            Out res = new_array({n, w}, out);
            nb::gil_scoped_release release;
            for (std::size_t i = 0; i < n; ++i) dyn.derivatives(s.data()[i], sd, out + i * w);
            return res;
          },
          "s"_a, "side"_a = "right", "d/ds of [M, C, g] at s, (n, 3 nv).");

  m.def(
      "accel_bounds",
      [](const PathDynamics& dyn, const In& s, const In& sd, const In& tau_min,
         const In& tau_max, long n_blocks, const std::string& side) {
        const std::size_t n = states(dyn, s, sd);
        const auto rows = constant_rows(dyn, tau_min, tau_max, n_blocks);
        const Side sde = side_of(side);
        double *d, *a;
        Out D = new_array({n}, d), A = new_array({n}, a);
        {
          nb::gil_scoped_release release;
          kinoreach::accel_bounds_batch(dyn, rows, s.data(), sd.data(), n, sde, d, a);
        }
        return std::make_pair(D, A);
      },
      "dyn"_a, "s"_a, "sd"_a, "tau_min"_a, "tau_max"_a, "n_blocks"_a = 0, "side"_a = "right",
      "(D, A) at the states (s, sd), eqs. (2)-(4).");

  m.def(
      "accel_candidates",
      [](const PathDynamics& dyn, const In& s, const In& sd, const In& tau_min,
         const In& tau_max, long n_blocks, const std::string& side) {
        const std::size_t n = states(dyn, s, sd);
        const auto rows = constant_rows(dyn, tau_min, tau_max, n_blocks);
        const Side sde = side_of(side);
        const std::size_t k = rows.rows();
        double *d, *a;
        Out D = new_array({n, k}, d), A = new_array({n, k}, a);
        {
          nb::gil_scoped_release release;
          kinoreach::accel_candidates_batch(dyn, rows, s.data(), sd.data(), n, sde, d, a);
        }
        return std::make_pair(D, A);
      },
      "dyn"_a, "s"_a, "sd"_a, "tau_min"_a, "tau_max"_a, "n_blocks"_a = 0, "side"_a = "right",
      "Per-row (D_i, A_i), each (n, K), eqs. (2)-(3).");

  m.def(
      "torque_sq_envelope",
      [](const PathDynamics& dyn, const In& s, const In& tau_min, const In& tau_max,
         long n_blocks, double beta_floor, const std::string& side) {
        const std::size_t n = points(s, "s");
        dyn.check_points(s.data(), n, "s");
        const auto rows = constant_rows(dyn, tau_min, tau_max, n_blocks);
        KINOREACH_REQUIRE(std::isfinite(beta_floor) && beta_floor >= 0.0, "beta_floor",
                           "must be finite and >= 0, got " + kinoreach::repr(beta_floor));
        const Side sde = side_of(side);
        double *lo, *hi;
        Out LO = new_array({n}, lo), HI = new_array({n}, hi);
        {
          nb::gil_scoped_release release;
          kinoreach::torque_sq_envelope_batch(dyn, rows, s.data(), n, sde, beta_floor, lo, hi);
        }
        return std::make_pair(LO, HI);
      },
      "dyn"_a, "s"_a, "tau_min"_a, "tau_max"_a, "n_blocks"_a = 0, "beta_floor"_a = 0.0,
      "side"_a = "right", "(y_lo, y_hi) = (C_l², C_u²) of the rows at s, eq. (7).");

  m.def(
      "joint_velocity_sq",
      [](const PathDynamics& dyn, const In& s, const In& v_max, const std::string& side) {
        const std::size_t n = points(s, "s");
        dyn.check_points(s.data(), n, "s");
        const std::size_t nv = vector_size(v_max, "v_max");
        KINOREACH_REQUIRE(nv == dyn.nv(), "v_max",
                           "expected " + std::to_string(dyn.nv()) + " values, got " +
                               std::to_string(nv));
        for (std::size_t i = 0; i < nv; ++i) {
          const double v = v_max.data()[i];
          KINOREACH_REQUIRE(v > 0.0, "v_max",  // inf disables a joint; NaN fails here
                             "must be > 0, got " + kinoreach::repr(v) + " at index " +
                                 std::to_string(i));
        }
        const Side sde = side_of(side);
        double* out;
        Out res = new_array({n, nv}, out);
        {
          nb::gil_scoped_release release;
          kinoreach::joint_velocity_sq_batch(dyn, v_max.data(), s.data(), n, sde, out);
        }
        return res;
      },
      "dyn"_a, "s"_a, "v_max"_a, "side"_a = "right",
      "Joint velocity candidates (v_i / |q'_i|)², (n, nv).");

  nb::class_<kinoreach::ClosedFormSet>(
      m, "ClosedFormSet", "X of constant limits on a dynamics cache (closed_form.hpp).")
      .def(
          "__init__",
          [](kinoreach::ClosedFormSet* self, const PathDynamics& dyn, const In& tau_min,
             const In& tau_max, long n_blocks, double beta_floor, const In& v_max) {
            new (self) kinoreach::ClosedFormSet(dyn, constant_rows(dyn, tau_min, tau_max, n_blocks),
                                                beta_floor, to_vector(v_max, "v_max"));
          },
          "dyn"_a, "tau_min"_a, "tau_max"_a, "n_blocks"_a, "beta_floor"_a, "v_max"_a)
      .def_prop_ro("n_rows", &kinoreach::ClosedFormSet::n_rows);

  kinoreach_bind_sets(m);

  m.def("backward_extreme", &backward_extreme, "xset"_a, "s0"_a, "sd0"_a, "lam"_a, "s_stop"_a,
        "rtol"_a, "atol"_a, "max_step"_a, "max_steps"_a, "grid"_a, "tangents"_a,
        "grid_lo_sq"_a, "grid_up_sq"_a,
        "T_b((s0, sd0), lam) of eqs. (12)-(14) down to s_stop or an exit from X (extreme.hpp): "
        "a dict of the end, the step points and the per-step dense output.");

  m.def(
      "dense_eval",
      [](const In& ends, const In& s_old, const In& h, const In& y_old, const In& F,
         const In& s) {
        const std::size_t n = vector_size(s_old, "s_old");
        KINOREACH_REQUIRE(n > 0, "s_old", "expected at least one step, got none");
        KINOREACH_REQUIRE(vector_size(ends, "ends") == n + 1, "ends",
                          "expected one value more than steps (" + std::to_string(n + 1) +
                              "), got " + std::to_string(ends.shape(0)));
        KINOREACH_REQUIRE(vector_size(h, "h") == n, "h", "expected one value per step");
        KINOREACH_REQUIRE(vector_size(y_old, "y_old") == n, "y_old",
                          "expected one value per step");
        KINOREACH_REQUIRE(F.ndim() == 2 && F.shape(0) == n &&
                              F.shape(1) == kinoreach::dopri::kDensePower,
                          "F", "expected shape (n_steps, 7)");
        const std::size_t m = points(s, "s");
        double* out;
        Out res = new_array({m}, out);
        const double *e = ends.data(), *so = s_old.data(), *hh = h.data(), *yo = y_old.data();
        const double *ff = F.data(), *sp = s.data();
        nb::gil_scoped_release release;
        for (std::size_t i = 0; i < m; ++i) {
          // step k spans [ends[k + 1], ends[k]] (right to left; the last one may end
          // inside its dense output's span, at an exit or switch): the first k with
          // ends[k + 1] <= s, else the last step
          std::size_t lo = 0, hi = n - 1;
          while (lo < hi) {
            const std::size_t mid = (lo + hi) / 2;
            if (e[mid + 1] <= sp[i]) hi = mid;
            else lo = mid + 1;
          }
          out[i] = kinoreach::dopri::DenseStep::eval(so[lo], hh[lo], yo[lo],
                                                     ff + lo * kinoreach::dopri::kDensePower, sp[i]);
        }
        return res;
      },
      "ends"_a, "s_old"_a, "h"_a, "y_old"_a, "F"_a, "s"_a,
      "y at s on the dense output of a trajectory's steps (DenseStep of dopri.hpp).");

  bind_control(m);
}
