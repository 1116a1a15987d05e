// kinoreach._core: the controller and the closed loop's kernels (controller.hpp,
// closed_loop.hpp), registered by bindings.cpp. As there, every precondition is checked
// before the data is touched (InvalidInput naming the field), outputs are allocated with
// the GIL held, and long loops run without it, polling for Ctrl-C between chunks.
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/pair.h>
#include <nanobind/stl/tuple.h>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "kinoreach/closed_loop.hpp"
#include "kinoreach/controller.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/path_dynamics.hpp"

namespace nb = nanobind;
using namespace nb::literals;

namespace {

using kinoreach::InvalidInput;

using In = nb::ndarray<const double, nb::c_contig, nb::device::cpu>;
// a (K, n) array of the rows' coefficients: any strides (slices of a larger grid's rows)
using Strided = nb::ndarray<const double, nb::ndim<2>, nb::device::cpu>;
using Out = nb::ndarray<nb::numpy, double>;
using OutInt = nb::ndarray<nb::numpy, std::int64_t>;

/// points per chunk of a long loop: the GIL is taken back between chunks for Ctrl-C
constexpr std::size_t kChunk = 1 << 15;

template <class T>
nb::ndarray<nb::numpy, T> new_array(std::initializer_list<std::size_t> shape, T*& data) {
  std::size_t n = 1;
  for (std::size_t d : shape) n *= d;
  data = new T[n ? n : 1];
  nb::capsule owner(data, [](void* p) noexcept { delete[] static_cast<T*>(p); });
  return nb::ndarray<nb::numpy, T>(data, shape, owner);
}

std::size_t vector_size(const In& a, const char* field) {
  KINOREACH_REQUIRE(a.ndim() == 1, field,
                    "expected a 1-d array, got " + std::to_string(a.ndim()) + " dimensions");
  return a.shape(0);
}

std::vector<double> to_vector(const In& a, const char* field) {
  const std::size_t n = vector_size(a, field);
  return std::vector<double>(a.data(), a.data() + n);
}

/// Runs body(begin, end) over [0, n) in chunks without the GIL, polling for Ctrl-C
/// between chunks (a KeyboardInterrupt set by the handler is raised with the GIL held).
template <class Body>
void chunked(std::size_t n, Body body) {
  if (n <= kChunk) {  // one chunk: a few hundred microseconds at most
    nb::gil_scoped_release release;
    body(std::size_t{0}, n);
    return;
  }
  for (std::size_t a = 0; a < n; a += kChunk) {
    {
      nb::gil_scoped_release release;
      body(a, std::min(n, a + kChunk));
    }
    if (PyErr_CheckSignals() != 0) throw nb::python_error();
  }
}

kinoreach::ControllerTable make_table(const In& knots, const In& coef, const In& inv_h) {
  KINOREACH_REQUIRE(coef.ndim() == 2 && coef.shape(1) == kinoreach::kControllerColumns,
                    "controller.coefficients", "expected an (n - 1, 10) array");
  std::vector<double> c(coef.data(), coef.data() + coef.shape(0) * coef.shape(1));
  return kinoreach::ControllerTable(to_vector(knots, "controller.s"), std::move(c),
                                    to_vector(inv_h, "controller.inv_h"));
}

Out lambda_batch(const kinoreach::ControllerTable& table, const In& s, const In& sd) {
  const std::size_t n = vector_size(s, "s");
  KINOREACH_REQUIRE(vector_size(sd, "sd") == n, "sd",
                    "expected " + std::to_string(n) + " values (one per s), got " +
                        std::to_string(sd.shape(0)));
  double* out;
  Out res = new_array<double>({n}, out);
  const double *sp = s.data(), *sdp = sd.data();
  chunked(n, [&](std::size_t a, std::size_t b) {
    table.lambda_batch(sp + a, sdp + a, b - a, out + a);
  });
  return res;
}

std::pair<Out, Out> inner_batch(const kinoreach::ControllerTable& table, const In& s) {
  const std::size_t n = vector_size(s, "s");
  double *zu, *zl;
  Out U = new_array<double>({n}, zu), L = new_array<double>({n}, zl);
  const double* sp = s.data();
  chunked(n, [&](std::size_t a, std::size_t b) {
    table.inner_batch(sp + a, b - a, zu + a, zl + a);
  });
  return {U, L};
}

std::tuple<Out, Out, Out, Out> affine_rows(const kinoreach::PathDynamics& dyn, const In& s,
                                           const In& tau_min, const In& tau_max,
                                           long n_blocks) {
  KINOREACH_REQUIRE(n_blocks >= 0 && n_blocks <= 64, "n_blocks",
                    "expected 0 ... 64 joint acceleration blocks, got " +
                        std::to_string(n_blocks));
  const kinoreach::ConstantRows rows(dyn.nv(), static_cast<std::size_t>(n_blocks),
                                     to_vector(tau_min, "tau_min"),
                                     to_vector(tau_max, "tau_max"));
  const std::size_t n = vector_size(s, "s");
  kinoreach::require_finite(s.data(), n, "s");
  dyn.check_points(s.data(), n, "s");
  const std::size_t K = rows.rows();
  double *aD, *bD, *aA, *bA;
  Out AD = new_array<double>({K, n}, aD), BD = new_array<double>({K, n}, bD),
      AA = new_array<double>({K, n}, aA), BA = new_array<double>({K, n}, bA);
  {
    nb::gil_scoped_release release;  // ~0.1 µs per row and point
    kinoreach::affine_rows_batch(dyn, rows, s.data(), n, aD, bD, aA, bA);
  }
  return {AD, BD, AA, BA};
}

/// One (K, n) coefficient array: its shape and the stride of its rows (in elements);
/// the stages must lie next to each other within a row.
std::size_t row_stride(const Strided& a, std::size_t K, std::size_t n, const char* field) {
  KINOREACH_REQUIRE(a.shape(0) == K && a.shape(1) == n, field,
                    "expected shape (" + std::to_string(K) + ", " + std::to_string(n) + ")");
  KINOREACH_REQUIRE(n <= 1 || a.stride(1) == 1, field,
                    "expected the stages of a row next to each other (stride 1)");
  KINOREACH_REQUIRE(a.stride(0) >= 0, field, "expected a non-negative row stride");
  return K <= 1 ? n : static_cast<std::size_t>(a.stride(0));
}

std::tuple<Out, Out, OutInt, Out, Out> field(const Strided& aD, const Strided& bD,
                                             const Strided& aA, const Strided& bA,
                                             const In& zu, const In& zl, const In& Y,
                                             bool constant, double level) {
  const std::size_t K = aD.shape(0), n = aD.shape(1);
  KINOREACH_REQUIRE(K > 0, "rows", "expected at least one row");
  const std::size_t st = row_stride(aD, K, n, "rows.aD");
  KINOREACH_REQUIRE(row_stride(bD, K, n, "rows.bD") == st &&
                        row_stride(aA, K, n, "rows.aA") == st &&
                        row_stride(bA, K, n, "rows.bA") == st,
                    "rows", "expected the four coefficient arrays laid out alike");
  KINOREACH_REQUIRE(vector_size(Y, "Y") == n, "Y",
                    "expected " + std::to_string(n) + " stage values, got " +
                        std::to_string(Y.shape(0)));
  if (constant) {
    KINOREACH_REQUIRE(level >= 0.0 && level <= 1.0, "level",
                      "must be in [0, 1], got " + kinoreach::repr(level));
  } else {
    KINOREACH_REQUIRE(vector_size(zu, "rows.zu") == n && vector_size(zl, "rows.zl") == n,
                      "rows.zu", "expected one inner boundary per stage");
  }
  double *F, *J, *D, *A;
  std::int64_t* mode;
  Out FF = new_array<double>({n}, F), JJ = new_array<double>({n}, J);
  OutInt MM = new_array<std::int64_t>({n}, mode);
  Out DD = new_array<double>({n}, D), AA = new_array<double>({n}, A);
  const kinoreach::StageRows r{aD.data(), bD.data(), aA.data(), bA.data(), K, n, st,
                               zu.data(), zl.data()};
  {
    nb::gil_scoped_release release;  // ~10 ns per row and stage
    kinoreach::collocation_field(r, constant, level, Y.data(), F, J, mode, D, A);
  }
  return {FF, JJ, MM, DD, AA};
}

nb::tuple newton(const Strided& aD, const Strided& bD, const Strided& aA, const Strided& bA,
                 const In& zu, const In& zl, const In& h, double y0, const In& guess,
                 bool constant, double level, long sweeps, long min_span, double rtol) {
  const std::size_t n = vector_size(h, "h");
  const std::size_t K = aD.shape(0);
  KINOREACH_REQUIRE(n > 0, "h", "expected at least one interval, got none");
  KINOREACH_REQUIRE(K > 0 && aD.shape(1) == 2 * n, "rows.aD",
                    "expected shape (K, " + std::to_string(2 * n) + "): two stages per interval");
  const std::size_t st = row_stride(aD, K, 2 * n, "rows.aD");
  KINOREACH_REQUIRE(row_stride(bD, K, 2 * n, "rows.bD") == st &&
                        row_stride(aA, K, 2 * n, "rows.aA") == st &&
                        row_stride(bA, K, 2 * n, "rows.bA") == st,
                    "rows", "expected the four coefficient arrays laid out alike");
  KINOREACH_REQUIRE(guess.ndim() == 2 && guess.shape(0) == n && guess.shape(1) == 2, "guess",
                    "expected shape (" + std::to_string(n) + ", 2)");
  if (constant) {
    KINOREACH_REQUIRE(level >= 0.0 && level <= 1.0, "level",
                      "must be in [0, 1], got " + kinoreach::repr(level));
  } else {
    KINOREACH_REQUIRE(vector_size(zu, "rows.zu") == 2 * n && vector_size(zl, "rows.zl") == 2 * n,
                      "rows.zu", "expected one inner boundary per stage");
  }
  KINOREACH_REQUIRE(sweeps > 0 && min_span > 0, "sweeps", "expected positive sweep limits");
  kinoreach::require_finite(h.data(), n, "h");
  double *Y, *y, *F, *D, *A;
  std::int64_t* mode;
  Out YY = new_array<double>({n, 2}, Y), yy = new_array<double>({n + 1}, y),
      FF = new_array<double>({n, 2}, F), DD = new_array<double>({n, 2}, D),
      AA = new_array<double>({n, 2}, A);
  OutInt MM = new_array<std::int64_t>({n, 2}, mode);
  std::copy(guess.data(), guess.data() + 2 * n, Y);
  const kinoreach::StageRows r{aD.data(), bD.data(), aA.data(), bA.data(), K, 2 * n, st,
                               zu.data(), zl.data()};
  kinoreach::NewtonOptions opt;
  opt.sweeps = static_cast<std::size_t>(sweeps);
  opt.min_span = static_cast<std::size_t>(min_span);
  opt.rtol = rtol;
  std::size_t done;
  {
    nb::gil_scoped_release release;  // a window: milliseconds
    done = kinoreach::gauss_newton(r, constant, level, h.data(), y0, opt, Y, y, F, mode, D, A);
  }
  return nb::make_tuple(done, yy, YY, FF, MM, DD, AA);
}

}  // namespace

void bind_control(nb::module_& m) {
  nb::class_<kinoreach::ControllerTable>(
      m, "ControllerTable", "The Theorem 1 controller's table (controller.hpp).")
      .def(nb::new_(&make_table), "knots"_a, "coefficients"_a, "inv_h"_a)
      .def_prop_ro("size", &kinoreach::ControllerTable::size)
      .def(
          "__call__",
          [](const kinoreach::ControllerTable& t, double s, double sd) {
            return t.lambda(s, sd);
          },
          "s"_a, "sd"_a, "λ at one state (any floats: NaN in, NaN out, as the reference).")
      .def("batch", &lambda_batch, "s"_a, "sd"_a, "λ at the states (s_i, sd_i).")
      .def("inner", &inner_batch, "s"_a, "(Z_u − band, Z_l + band) at s.");

  m.def("collocation_rows", &affine_rows, "dyn"_a, "s"_a, "tau_min"_a, "tau_max"_a,
        "n_blocks"_a = 0,
        "(aD, bD, aA, bA), each (K, n): D_i = aD + bD y, A_i = aA + bA y at s (closed_loop.hpp).");
  m.def("collocation_field", &field, "aD"_a, "bD"_a, "aA"_a, "bA"_a, "zu"_a, "zl"_a, "Y"_a,
        "constant"_a, "level"_a,
        "(F, dF/dy, mode, D, A) at stage values Y (closed_loop.hpp).");
  m.def("collocation_newton", &newton, "aD"_a, "bD"_a, "aA"_a, "bA"_a, "zu"_a, "zl"_a, "h"_a,
        "y0"_a, "guess"_a, "constant"_a, "level"_a, "sweeps"_a, "min_span"_a, "rtol"_a,
        "(done, y, Y, F, mode, D, A): the Newton solve of the Gauss collocation "
        "(closed_loop.hpp).");
}
