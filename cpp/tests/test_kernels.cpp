// Unit tests of the kernels on synthetic data, without Python: run by ctest, and by
// .ci/sanitize under AddressSanitizer + UndefinedBehaviorSanitizer.
#include <cmath>
#include <cstdio>
#include <functional>
#include <limits>
#include <string>
#include <vector>

#include "kinoreach/candidates.hpp"
#include "check.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/path_dynamics.hpp"

namespace {

using kinoreach_test::failures;
using kinoreach_test::raises;

bool close(double a, double b, double rtol = 1e-14) {
  return std::fabs(a - b) <= rtol * std::fmax(1.0, std::fmax(std::fabs(a), std::fabs(b)));
}

constexpr double kInf = std::numeric_limits<double>::infinity();

// A cache with nv = 1 (6 columns) on [0, 1] in three panels [0, .25], [.25, .5], [.5, 1]:
// column j of panel k is the polynomial (j + 1) u² + k u + 0.5 j in its local u.
struct Synthetic {
  std::vector<double> starts{0.0, 0.25, 0.5}, half{0.125, 0.125, 0.25}, centres;
  std::vector<double> coef;  // (3, 3, 6)
  Synthetic() {
    for (std::size_t k = 0; k < 3; ++k) centres.push_back(starts[k] + half[k]);
    coef.resize(3 * 3 * 6);
    for (std::size_t k = 0; k < 3; ++k) {
      for (std::size_t j = 0; j < 6; ++j) {
        coef[(0 * 3 + k) * 6 + j] = static_cast<double>(j + 1);
        coef[(1 * 3 + k) * 6 + j] = static_cast<double>(k);
        coef[(2 * 3 + k) * 6 + j] = 0.5 * static_cast<double>(j);
      }
    }
  }
  kinoreach::PathDynamics make() const {
    return kinoreach::PathDynamics(coef, starts, half, centres, 2, 6, 0.0, 1.0);
  }
  double exact(std::size_t k, std::size_t j, double s) const {
    const double u = (s - centres[k]) / half[k];
    return static_cast<double>(j + 1) * u * u + static_cast<double>(k) * u +
           0.5 * static_cast<double>(j);
  }
};

void test_panels_and_values() {
  const Synthetic syn;
  const auto dyn = syn.make();
  using kinoreach::Side;
  CHECK(dyn.nv() == 1 && dyn.degree() == 2 && dyn.n_panels() == 3);
  CHECK(dyn.panel(0.0, Side::right) == 0);
  CHECK(dyn.panel(0.0, Side::left) == 0);  // clamped
  CHECK(dyn.panel(0.25, Side::right) == 1);
  CHECK(dyn.panel(0.25, Side::left) == 0);
  CHECK(dyn.panel(0.3, Side::left) == 1);
  CHECK(dyn.panel(1.0, Side::right) == 2);
  double out[6];
  for (double s : {0.0, 0.1, 0.25, 0.4, 0.5, 0.77, 1.0}) {
    for (Side side : {Side::right, Side::left}) {
      const std::size_t k = dyn.panel(s, side);
      dyn.values(s, side, 0, 6, out);
      for (std::size_t j = 0; j < 6; ++j) CHECK(close(out[j], syn.exact(k, j, s)));
      dyn.values(s, side, 2, 5, out);  // a column range gives the same values
      for (std::size_t j = 2; j < 5; ++j) CHECK(close(out[j - 2], syn.exact(k, j, s)));
    }
  }
  // d/ds of columns 3..5: (2 (j + 1) u + k) / half
  for (double s : {0.1, 0.25, 0.6}) {
    const std::size_t k = dyn.panel(s, Side::right);
    const double u = (s - syn.centres[k]) / syn.half[k];
    dyn.derivatives(s, Side::right, out);
    for (std::size_t j = 3; j < 6; ++j) {
      const double want = (2.0 * static_cast<double>(j + 1) * u + static_cast<double>(k)) /
                          syn.half[k];
      CHECK(close(out[j - 3], want));
    }
  }
}

void test_cache_errors() {
  const Synthetic syn;
  auto with = [&](std::function<void(Synthetic&)> edit, double s_lo = 0.0) {
    return [edit, s_lo, &syn] {
      Synthetic bad = syn;
      edit(bad);
      kinoreach::PathDynamics(bad.coef, bad.starts, bad.half, bad.centres, 2, 6, s_lo, 1.0);
    };
  };
  CHECK(raises(with([](Synthetic& b) { b.coef[7] = std::nan(""); }), "cache.coef"));
  CHECK(raises(with([](Synthetic& b) { b.coef.pop_back(); }), "cache.coef"));
  CHECK(raises(with([](Synthetic& b) { b.starts[1] = 0.0; }), "cache.starts"));
  CHECK(raises(with([](Synthetic& b) { b.half[2] = -0.25; }), "cache.half"));
  CHECK(raises(with([](Synthetic& b) { b.centres.pop_back(); }), "cache.centres"));
  CHECK(raises(with([](Synthetic& b) { b.centres[0] = 0.3; }), "cache.centres"));
  CHECK(raises(with([](Synthetic&) {}, -0.5), "cache.s_lo"));
  CHECK(raises(with([](Synthetic& b) {
                  b.starts.clear();
                  b.half.clear();
                  b.centres.clear();
                  b.coef.clear();
                }),
               "cache.starts"));
  const auto dyn = syn.make();
  const double bad[] = {0.5, std::nan(""), 2.0};
  CHECK(raises([&] { dyn.check_points(bad, 2, "s"); }, "s"));
  CHECK(raises([&] { dyn.check_points(bad + 2, 1, "s"); }, "s"));
  dyn.check_points(bad, 1, "s");  // in range: no throw
}

void test_candidates() {
  using kinoreach::ConstantRows;
  using kinoreach::RowValues;
  // two rows: M = (2, -1), C = (1, 0.5), g = (0.5, 0), limits [-4, 4] and [-1, 3]
  const ConstantRows rows(2, 0, {-4.0, -1.0}, {4.0, 3.0});
  RowValues v(2);
  v.M = {2.0, -1.0};
  v.C = {1.0, 0.5};
  v.g = {0.5, 0.0};
  const double y = 0.7;
  double D[2], A[2];
  kinoreach::accel_candidates(rows, v, y, D, A);
  CHECK(close(D[0], (-4.0 - 0.5 - y) / 2.0));
  CHECK(close(A[0], (4.0 - 0.5 - y) / 2.0));
  CHECK(close(D[1], (3.0 - 0.5 * y) / -1.0));  // M < 0: the bounds swap
  CHECK(close(A[1], (-1.0 - 0.5 * y) / -1.0));
  double Dm, Am;
  kinoreach::accel_bounds(rows, v, y, Dm, Am);
  CHECK(Dm == std::fmax(D[0], D[1]) && Am == std::fmin(A[0], A[1]));

  // the envelope is where max D_i <= min A_i: check it against a scan of y
  kinoreach::EnvelopeWork work(2);
  double y_lo, y_hi;
  kinoreach::torque_sq_envelope(rows, v, 0.0, work, y_lo, y_hi);
  CHECK(y_lo >= 0.0 && y_hi > y_lo && std::isfinite(y_hi));
  kinoreach::accel_bounds(rows, v, y_hi * (1 - 1e-9), Dm, Am);
  CHECK(Dm <= Am);
  kinoreach::accel_bounds(rows, v, y_hi * (1 + 1e-9), Dm, Am);
  CHECK(Dm > Am);

  // zero inertia: |M_1| <= 1e-9 max |M| leaves the row out of D and A
  v.M = {2.0, 1e-10};
  kinoreach::accel_candidates(rows, v, y, D, A);
  CHECK(D[1] == -kInf && A[1] == kInf && std::isfinite(D[0]));
  // ... but not out of the envelope: its state constraint −1 <= 0.5 y <= 3 gives y <= 6
  v.M = {2.0, 0.0};
  kinoreach::torque_sq_envelope(rows, v, 0.0, work, y_lo, y_hi);
  CHECK(close(y_hi, 6.0, 1e-12));
  // a violated speed-independent pair: g_1 = 5 > τ_max,1 with C_1 = 0 empties the slice
  v.C = {1.0, 0.0};
  v.g = {0.5, 5.0};
  kinoreach::torque_sq_envelope(rows, v, 0.0, work, y_lo, y_hi);
  CHECK(y_lo == kInf);

  // acceleration blocks: rows (q', q'', 0) appended and judged as their own group
  const ConstantRows rows2(1, 1, {-4.0, -2.0}, {4.0, 2.0});
  RowValues v2(2);
  const double stacked[] = {1e-6, 0.3, 2.0, 1.0, 0.5};  // q', q'', M, C, g
  v2.fill(stacked, 1, 1);
  CHECK(v2.M[1] == 1e-6 && v2.C[1] == 0.3 && v2.g[1] == 0.0);
  kinoreach::accel_candidates(rows2, v2, y, D, A);
  CHECK(std::isfinite(D[1]) && std::isfinite(A[1]));  // tiny against its own group only

  CHECK(raises([] { ConstantRows(2, 0, {-1.0}, {1.0, 1.0}); }, "tau_min"));
  CHECK(raises([] { ConstantRows(2, 0, {-1.0, 2.0}, {1.0, 1.0}); }, "tau_min"));
  CHECK(raises([] { ConstantRows(1, 0, {-1.0}, {kInf}); }, "tau_max"));

  double vel[2];
  const double dq[] = {0.5, 0.0}, vmax[] = {2.0, 1.0};
  kinoreach::joint_velocity_sq(dq, vmax, 2, vel);
  CHECK(vel[0] == 16.0 && vel[1] == kInf);
}

void test_batches() {
  const Synthetic syn;
  const auto dyn = syn.make();
  const kinoreach::ConstantRows rows(1, 1, {-40.0, -20.0}, {40.0, 20.0});
  const std::vector<double> s{0.0, 0.25, 0.6, 1.0}, sd{0.0, 0.5, 1.0, 2.0};
  std::vector<double> D(4), A(4), Di(8), Ai(8), lo(4), hi(4), vel(4);
  kinoreach::accel_bounds_batch(dyn, rows, s.data(), sd.data(), 4, kinoreach::Side::right,
                                D.data(), A.data());
  kinoreach::accel_candidates_batch(dyn, rows, s.data(), sd.data(), 4,
                                    kinoreach::Side::right, Di.data(), Ai.data());
  for (std::size_t p = 0; p < 4; ++p) {
    CHECK(D[p] == std::fmax(Di[2 * p], Di[2 * p + 1]));
    CHECK(A[p] == std::fmin(Ai[2 * p], Ai[2 * p + 1]));
  }
  kinoreach::torque_sq_envelope_batch(dyn, rows, s.data(), 4, kinoreach::Side::right, 0.0,
                                      lo.data(), hi.data());
  for (std::size_t p = 0; p < 4; ++p) CHECK(lo[p] >= 0.0 && !std::isnan(hi[p]));
  const double vmax[] = {3.0};
  kinoreach::joint_velocity_sq_batch(dyn, vmax, s.data(), 4, kinoreach::Side::right,
                                     vel.data());
  for (std::size_t p = 0; p < 4; ++p) {
    const double dq = syn.exact(dyn.panel(s[p], kinoreach::Side::right), 1, s[p]);
    CHECK(close(vel[p], (3.0 / std::fabs(dq)) * (3.0 / std::fabs(dq))));
  }
}

}  // namespace

int main() {
  test_panels_and_values();
  test_cache_errors();
  test_candidates();
  test_batches();
  if (failures) {
    std::fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  std::puts("kernels: all checks passed");
  return 0;
}
