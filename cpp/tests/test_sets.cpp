// Unit tests of the set kernels (columns.hpp, condition.hpp, slopes.hpp, roots.hpp) on a
// synthetic two-joint cache, without Python: run by ctest, and by .ci/sanitize under
// AddressSanitizer + UndefinedBehaviorSanitizer.
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "kinoreach/closed_form.hpp"
#include "kinoreach/columns.hpp"
#include "kinoreach/condition.hpp"
#include "check.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/path_dynamics.hpp"
#include "kinoreach/roots.hpp"
#include "kinoreach/slopes.hpp"

namespace {

using kinoreach_test::failures;

bool close(double a, double b, double rtol) {
  return std::fabs(a - b) <= rtol * std::fmax(1.0, std::fmax(std::fabs(a), std::fabs(b)));
}

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
using kinoreach::Side;

// nv = 2 on one panel [0, 1] (centre 0.5, half 0.5), each column a + b u of u = 2 s − 1:
// q, q' = [1, 0.5 + 0.2 u], q'' = [0.1 u, 0.2], M = [2 + 0.5 u, 1 − 0.3 u],
// C = [0.3 + 0.1 u, −0.2 + 0.05 u], g = [1 + 0.2 u, 0.5]
kinoreach::PathDynamics synthetic() {
  const double a[12] = {0, 0, 1, 0.5, 0, 0.2, 2, 1, 0.3, -0.2, 1, 0.5};
  const double b[12] = {1, 1, 0, 0.2, 0.1, 0, 0.5, -0.3, 0.1, 0.05, 0.2, 0};
  std::vector<double> coef(2 * 12);
  for (std::size_t j = 0; j < 12; ++j) {
    coef[j] = b[j];        // highest power first: u¹
    coef[12 + j] = a[j];   // u⁰
  }
  return kinoreach::PathDynamics(coef, {0.0}, {0.5}, {0.5}, 1, 12, 0.0, 1.0);
}

kinoreach::SetColumns columns(std::vector<double> v_blocks = {}) {
  kinoreach::ConstantRows rows(2, 0, {-5.0, -3.0}, {5.0, 3.0});
  kinoreach::ClosedFormSet x(synthetic(), rows, 0.0, {});
  return kinoreach::SetColumns(x, std::move(v_blocks));
}

/// C_u² at s: the smallest upper column.
double up_sq(const kinoreach::SetColumns& c, double s) {
  kinoreach::SetColumns::Work w(c);
  std::vector<double> up(c.n_upper()), lo(2);
  c.at(s, Side::right, w);
  c.columns(w, up.data(), lo.data());
  return up[kinoreach::first_min(up.data(), up.size())];
}

void test_columns_bound_the_admissible_speeds() {
  const auto c = columns();
  CHECK(c.n_upper() == 4 && c.n_lower() == 2);
  for (double s : {0.0, 0.3, 0.7, 1.0}) {
    kinoreach::SetColumns::Work w(c);
    c.at(s, Side::right, w);
    const double y = up_sq(c, s);
    CHECK(std::isfinite(y) && y > 0.0);
    // eq. (7): D <= A below C_u², D = A at it, D > A above
    double D, A;
    kinoreach::accel_bounds(c.xset().rows(), w.p.v, 0.999 * y, D, A);
    CHECK(D < A);
    kinoreach::accel_bounds(c.xset().rows(), w.p.v, y, D, A);
    CHECK(close(D, A, 1e-12));
    kinoreach::accel_bounds(c.xset().rows(), w.p.v, 1.001 * y, D, A);
    CHECK(D > A);
  }
}

void test_velocity_columns_and_active_rule() {
  const auto c = columns({0.1, 2.0});
  CHECK(c.n_upper() == 6);
  kinoreach::SetColumns::Work w(c);
  std::vector<double> up(6), lo(2);
  c.at(0.5, Side::right, w);  // q' = [1, 0.5]
  c.columns(w, up.data(), lo.data());
  CHECK(up[4] == 0.1 * 0.1 && up[5] == 16.0);
  CHECK(kinoreach::first_min(up.data(), 6) == 4);
  const double x[4] = {3.0, 1.0, 1.0, kNaN};
  CHECK(kinoreach::first_min(x, 3) == 1 && kinoreach::first_max(x, 3) == 0);
  CHECK(kinoreach::first_min(x, 4) == 3 && kinoreach::first_max(x, 4) == 3);
  bool raised = false;
  try {
    columns({0.1});
  } catch (const kinoreach::InvalidInput& e) {
    raised = e.field() == "v_blocks";
  }
  CHECK(raised);
}

void test_slope_and_condition() {
  const auto c = columns();
  kinoreach::SlopeWork sw(c);
  for (double s : {0.2, 0.45, 0.8}) {
    double v = 0.0, m = 0.0;
    kinoreach::boundary_slope(c, sw, true, s, Side::right, v, m);
    CHECK(close(v, std::sqrt(up_sq(c, s)), 1e-15));
    const double h = 1e-6;  // a central difference of C_u
    const double fd = (std::sqrt(up_sq(c, s + h)) - std::sqrt(up_sq(c, s - h))) / (2 * h);
    CHECK(close(m, fd, 1e-6));
    // S with the known pair equals S with the tied candidates' slope
    kinoreach::SetColumns::Work w(c);
    std::vector<double> up(4), lo(2);
    c.at(s, Side::right, w);
    c.columns(w, up.data(), lo.data());
    kinoreach::ConditionWork cw(c);
    const std::size_t k = kinoreach::first_min(up.data(), 4);
    const double S_known = kinoreach::condition_known(c, cw, true, s, k, Side::right);
    CHECK(S_known == kinoreach::condition_s(c, sw, true, s, Side::right));
    CHECK(std::isfinite(S_known));
    double lv = 1.0, lm = 1.0;  // C_l = 0 here: no pair raises it
    kinoreach::boundary_slope(c, sw, false, s, Side::left, lv, lm);
    CHECK(lv == 0.0 && lm == 0.0);
  }
  double third[2];
  c.xset().dyn().third(0.3, Side::right, third);  // d/ds of q'' = [0.1 u, 0.2]: [0.2, 0]
  CHECK(close(third[0], 0.2, 1e-15) && third[1] == 0.0);
}

void test_illinois() {
  const double r = kinoreach::illinois([](double x) { return x * x - 2.0; }, 1.0, 2.0, -1.0,
                                       2.0, 1e-14);
  CHECK(std::fabs(r - std::sqrt(2.0)) <= 1e-14);
  // a jump, no root: the bracket still closes on the sign change
  const double j = kinoreach::illinois([](double x) { return x < 0.3 ? -1.0 : 1.0; }, 0.0,
                                       1.0, -1.0, 1.0, 1e-13);
  CHECK(std::fabs(j - 0.3) <= 1e-13);
  bool raised = false;
  try {
    kinoreach::illinois([](double x) { return x * x * x - 0.5; }, 0.0, 1.0, -0.5, 0.5, 1e-15,
                        1);
  } catch (const kinoreach::IntegrationFailure& e) {
    raised = std::string(e.what()).find("still open after 1 iterations") != std::string::npos;
  }
  CHECK(raised);
}

}  // namespace

int main() {
  test_columns_bound_the_admissible_speeds();
  test_velocity_columns_and_active_rule();
  test_slope_and_condition();
  test_illinois();
  if (failures) std::fprintf(stderr, "%d failure(s)\n", failures);
  return failures ? 1 : 0;
}
