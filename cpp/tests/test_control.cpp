// Unit tests of the controller table and the closed loop's kernels (controller.hpp,
// closed_loop.hpp) on synthetic data, without Python: run by ctest, and by .ci/sanitize
// under AddressSanitizer + UndefinedBehaviorSanitizer.
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "kinoreach/closed_loop.hpp"
#include "kinoreach/controller.hpp"
#include "check.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/path_dynamics.hpp"

namespace {

using kinoreach_test::failures;
using kinoreach_test::raises;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// knots 0, 0.5, 0.5, 1 (a zero-width interval in the middle): Z_u² = 4 and Z_l² = 1
// on [0, 0.5] (constants), Z_u² = 4 + 5 t and Z_l² = 1 − t on [0.5, 1]; no band
kinoreach::ControllerTable table() {
  std::vector<double> coef = {4, 0, 0, 0, 1, 0, 0, 0, 0, 0,
                              4, 0, 0, 0, 1, 0, 0, 0, 0, 0,
                              4, 5, 0, 0, 1, -1, 0, 0, 0, 0};
  return kinoreach::ControllerTable({0.0, 0.5, 0.5, 1.0}, coef, {2.0, 0.0, 2.0});
}

void test_lambda() {
  const auto t = table();
  // Z_u = 2, Z_l = 1 on [0, 0.5]: λ = (ṡ − 2) / (1 − 2), clipped
  CHECK(t.lambda(0.25, 2.0) == 0.0);
  CHECK(t.lambda(0.25, 1.0) == 1.0);
  CHECK(t.lambda(0.25, 1.5) == 0.5);
  CHECK(t.lambda(0.25, 3.0) == 0.0);  // above Z_u: full deceleration
  CHECK(t.lambda(0.25, 0.0) == 1.0);  // below Z_l: full acceleration
  // at s = 1: Z_u = 3, Z_l = 0; held beyond the ends
  CHECK(t.lambda(1.0, 1.5) == 0.5);
  CHECK(t.lambda(7.0, 1.5) == 0.5);
  CHECK(t.lambda(-7.0, 1.5) == 0.5);
  CHECK(t.lambda(-kInf, 1.5) == 0.5 && t.lambda(kInf, 1.5) == 0.5);
  CHECK(std::isnan(t.lambda(kNaN, 1.5)));  // NaN in, NaN out, as the reference
  CHECK(std::isnan(t.lambda(0.25, kNaN)));
  // the interval search: searchsorted(knots, s, "right") − 1 clamped, any hint
  for (std::size_t hint : {0u, 1u, 2u, 99u}) {
    CHECK(t.interval(0.25, hint) == 0);
    CHECK(t.interval(0.5, hint) == 2);  // past both equal knots
    CHECK(t.interval(0.75, hint) == 2);
    CHECK(t.interval(1.0, hint) == 2);
    CHECK(t.interval(-1.0, hint) == 0);
    CHECK(t.interval(kNaN, hint) == 2);
  }
  // batches give the one-state answers, sorted or not
  const std::vector<double> s = {0.9, 0.1, 0.5, 0.6, 0.6, -1.0, 2.0};
  const std::vector<double> sd = {1.0, 1.2, 1.9, 0.5, 2.5, 1.5, 1.5};
  std::vector<double> out(s.size()), zu(s.size()), zl(s.size());
  t.lambda_batch(s.data(), sd.data(), s.size(), out.data());
  t.inner_batch(s.data(), s.size(), zu.data(), zl.data());
  for (std::size_t i = 0; i < s.size(); ++i) {
    CHECK(out[i] == t.lambda(s[i], sd[i]));
    CHECK(out[i] >= 0.0 && out[i] <= 1.0);
    double u, l;
    t.inner(s[i], t.interval(s[i], 0), u, l);
    CHECK(zu[i] == u && zl[i] == l);
  }
}

void test_table_checks() {
  const std::vector<double> c(10, 0.0);
  CHECK(raises([&] { kinoreach::ControllerTable({0.0}, {}, {}); }, "controller.s"));
  CHECK(raises([&] { kinoreach::ControllerTable({1.0, 0.0}, c, {1.0}); }, "controller.s"));
  CHECK(raises([&] { kinoreach::ControllerTable({0.0, kNaN}, c, {1.0}); }, "controller.s"));
  CHECK(raises([&] { kinoreach::ControllerTable({0.0, 1.0}, {1.0}, {1.0}); },
               "controller.coefficients"));
  std::vector<double> bad = c;
  bad[3] = kInf;
  CHECK(raises([&] { kinoreach::ControllerTable({0.0, 1.0}, bad, {1.0}); },
               "controller.coefficients"));
  CHECK(raises([&] { kinoreach::ControllerTable({0.0, 1.0}, c, {}); }, "controller.inv_h"));
  CHECK(raises([&] { kinoreach::ControllerTable({0.0, 1.0}, c, {-1.0}); }, "controller.inv_h"));
}

// one joint (nv = 1) on [0, 1], one constant panel: q' = 2, q'' = 3, M = m, C = 0.5,
// g = 1 (the columns [q, q', q'', M, C, g])
kinoreach::PathDynamics cache(double m) {
  std::vector<double> coef = {0.0, 2.0, 3.0, m, 0.5, 1.0};
  return kinoreach::PathDynamics(coef, {0.0}, {0.5}, {0.5}, 0, 6, 0.0, 1.0);
}

void test_affine_rows() {
  // torque row −3 <= M s̈ + 0.5 y + 1 <= 5 and an acceleration row −4 <= 2 s̈ + 3 y <= 6
  const kinoreach::ConstantRows rows(1, 1, {-3.0, -4.0}, {5.0, 6.0});
  const double s[2] = {0.2, 0.7};
  double aD[4], bD[4], aA[4], bA[4];
  kinoreach::affine_rows_batch(cache(2.0), rows, s, 2, aD, bD, aA, bA);
  for (int j = 0; j < 2; ++j) {  // (K, n): row 0 at [j], row 1 at [2 + j]
    CHECK(aD[j] == (-3.0 - 1.0) / 2.0 && aA[j] == (5.0 - 1.0) / 2.0 && bD[j] == -0.5 / 2.0);
    CHECK(aD[2 + j] == -4.0 / 2.0 && aA[2 + j] == 6.0 / 2.0 && bA[2 + j] == -3.0 / 2.0);
  }
  // M < 0 swaps the bounds; M = 0 is a zero-inertia row: (−inf, inf), slope 0
  kinoreach::affine_rows_batch(cache(-2.0), rows, s, 1, aD, bD, aA, bA);
  CHECK(aD[0] == (5.0 - 1.0) / -2.0 && aA[0] == (-3.0 - 1.0) / -2.0);
  const kinoreach::ConstantRows torque(1, 0, {-3.0}, {5.0});
  kinoreach::affine_rows_batch(cache(0.0), torque, s, 1, aD, bD, aA, bA);
  CHECK(aD[0] == -kInf && aA[0] == kInf && bD[0] == 0.0 && bA[0] == 0.0);
}

void test_field() {
  // two rows, three stages (row stride 4: a slice of a wider array)
  const double aD[8] = {-1.0, -2.0, -3.0, 9, -kInf, -1.0, -1.0, 9};
  const double bD[8] = {0.0, 0.0, 0.0, 9, 0.0, 0.5, 0.0, 9};
  const double aA[8] = {2.0, 2.0, 2.0, 9, kInf, 1.0, 0.5, 9};
  const double bA[8] = {0.0, 0.0, 0.0, 9, 0.0, 0.0, 0.0, 9};
  const double zu[3] = {2.0, 2.0, 2.0}, zl[3] = {1.0, 1.0, 1.0};
  const double Y[3] = {2.25, 4.0, 0.25};
  const kinoreach::StageRows r{aD, bD, aA, bA, 2, 3, 4, zu, zl};
  double F[3], J[3], D[3], A[3];
  std::int64_t mode[3];
  kinoreach::collocation_field(r, false, 0.0, Y, F, J, mode, D, A);
  // stage 0: D = max(−1, −inf) = −1 (row 0), A = min(2, inf) = 2 (row 0); ṡ = 1.5: λ = 0.5
  CHECK(D[0] == -1.0 && A[0] == 2.0 && F[0] == 2.0 * (-1.0 + 0.5 * 3.0));
  CHECK(mode[0] == 1 + 3 * (0 + 2 * 0));
  CHECK(J[0] == 2.0 * 0.0 + (3.0 * (1.0 / -1.0)) / 1.5);
  // stage 1: D = max(−2, −1 + 0.5 · 4 = 1) = 1 (row 1), A = min(2, 1) = 1 (row 1); ṡ = 2: λ = 0
  CHECK(D[1] == 1.0 && A[1] == 1.0 && mode[1] == 0 + 3 * (1 + 2 * 1));
  CHECK(J[1] == 2.0 * 0.5 + 0.0);
  // stage 2: ṡ = 0.5 below Z_l: λ = 1, A = min(2, 0.5) = 0.5 (row 1)
  CHECK(F[2] == 2.0 * (-1.0 + 1.0 * (0.5 - -1.0)) && mode[2] == 2 + 3 * (1 + 2 * 1));
  // a constant controller: λ = level everywhere, clip 0
  kinoreach::collocation_field(r, true, 0.25, Y, F, J, mode, D, A);
  CHECK(F[0] == 2.0 * (-1.0 + 0.25 * 3.0) && mode[0] == 0 && J[0] == 0.0);
  // NaN stage values: the first NaN row, as NumPy's argmax / argmin
  const double Yn[3] = {kNaN, kNaN, kNaN};
  kinoreach::collocation_field(r, false, 0.0, Yn, F, J, mode, D, A);
  CHECK(std::isnan(F[1]) && mode[1] / 3 == 0);
}

void test_scan_and_newton() {
  // the scan equals the plain recurrence (to rounding) across several blocks of 64
  const std::size_t n = 150;
  std::vector<double> phi(n), psi(n), y(n + 1);
  for (std::size_t k = 0; k < n; ++k) {
    phi[k] = 1.0 + 0.001 * static_cast<double>(k % 7);
    psi[k] = 0.01 * static_cast<double>(k % 5) - 0.02;
  }
  kinoreach::linear_scan(phi.data(), psi.data(), n, 0.5, y.data());
  double ref = 0.5;
  CHECK(y[0] == 0.5);
  for (std::size_t k = 0; k < n; ++k) {
    ref = phi[k] * ref + psi[k];
    CHECK(std::fabs(y[k + 1] - ref) <= 1e-13 * std::fabs(ref) + 1e-15);
  }
  // one row with D = A = 1 (aD = 1, aA = 1): F = 2 whatever λ, so y = y0 + 2 s exactly
  // after one sweep (Gauss collocation integrates constants exactly)
  const std::size_t m = 10;
  std::vector<double> aD(2 * m, 1.0), bD(2 * m, 0.0), aA(2 * m, 1.0), bA(2 * m, 0.0);
  std::vector<double> zu(2 * m, 2.0), zl(2 * m, 1.0), h(m, 0.1), Y(2 * m, 1.0), yy(m + 1),
      F(2 * m), D(2 * m), A(2 * m);
  std::vector<std::int64_t> mode(2 * m);
  const kinoreach::StageRows r{aD.data(), bD.data(), aA.data(), bA.data(), 1, 2 * m, 2 * m,
                               zu.data(), zl.data()};
  const std::size_t done = kinoreach::gauss_newton(r, false, 0.0, h.data(), 1.0, {}, Y.data(),
                                                   yy.data(), F.data(), mode.data(), D.data(),
                                                   A.data());
  CHECK(done == m);
  for (std::size_t k = 0; k <= m; ++k) {
    CHECK(std::fabs(yy[k] - (1.0 + 0.2 * static_cast<double>(k))) <= 1e-13);
  }
  for (std::size_t j = 0; j < 2 * m; ++j) CHECK(F[j] == 2.0 && D[j] == 1.0 && A[j] == 1.0);
  // stage values that are not numbers converge nowhere: no prefix
  std::vector<double> bad(2 * m, kNaN);
  CHECK(kinoreach::gauss_newton(r, true, 0.5, h.data(), kNaN, {}, bad.data(), yy.data(),
                                F.data(), mode.data(), D.data(), A.data()) == 0);
}

}  // namespace

int main() {
  test_lambda();
  test_table_checks();
  test_affine_rows();
  test_field();
  test_scan_and_newton();
  if (failures) {
    std::fprintf(stderr, "%d failure(s)\n", failures);
    return 1;
  }
  std::puts("controller and closed-loop kernels: all passed");
  return 0;
}
