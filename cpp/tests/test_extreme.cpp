// Unit tests of the integrator (dopri.hpp) and of T_b (extreme.hpp) on synthetic caches
// whose trajectories are known in closed form, without Python: run by ctest, and by
// .ci/sanitize under AddressSanitizer + UndefinedBehaviorSanitizer.
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

#include "kinoreach/closed_form.hpp"
#include "kinoreach/dopri.hpp"
#include "check.hpp"
#include "kinoreach/errors.hpp"
#include "kinoreach/extreme.hpp"
#include "kinoreach/path_dynamics.hpp"

namespace {

using kinoreach_test::failures;
using kinoreach_test::raises;

bool near(double a, double b, double tol) { return std::fabs(a - b) <= tol; }

using kinoreach::ClosedFormSet;
using kinoreach::ConstantRows;
using kinoreach::End;
using kinoreach::ExtremeOptions;
using kinoreach::PathDynamics;

/// A cache of degree 1 on [0, 1] whose columns are affine in s: column j is
/// value[j] + slope[j] s on every panel (the panels' ends are `cuts`).
PathDynamics affine_cache(const std::vector<double>& value, const std::vector<double>& slope,
                          const std::vector<double>& cuts) {
  const std::size_t w = value.size(), n = cuts.size() - 1;
  std::vector<double> starts, half, centres, coef(2 * n * w);
  for (std::size_t k = 0; k < n; ++k) {
    starts.push_back(cuts[k]);
    half.push_back(0.5 * (cuts[k + 1] - cuts[k]));
    centres.push_back(cuts[k] + half.back());
    for (std::size_t j = 0; j < w; ++j) {  // value + slope (c + h u), highest power first
      coef[(0 * n + k) * w + j] = slope[j] * half.back();
      coef[(1 * n + k) * w + j] = value[j] + slope[j] * centres.back();
    }
  }
  return PathDynamics(coef, starts, half, centres, 1, w, 0.0, 1.0);
}

/// One joint, M = 1, C = g = 0, q' = 1, τ in [−1, 2], |q̇| <= 1.5: D = −1, A = 2 and
/// C_u² = 2.25, so y = ṡ² is affine in s along every trajectory.
ClosedFormSet one_joint() {
  // columns q, q', q'', M, C, g
  auto dyn = affine_cache({0.0, 1.0, 0.0, 1.0, 0.0, 0.0}, {1.0, 0.0, 0.0, 0.0, 0.0, 0.0},
                          {0.0, 0.3, 1.0});
  return ClosedFormSet(dyn, ConstantRows(1, 0, {-1.0}, {2.0}), 0.0, {1.5});
}

const std::function<void()> no_poll;

void test_dense_output_and_brent() {
  // y' = −2 y from y(1) = 1 going left: y = e^{2 (1 − s)}
  auto rhs = [](double, double y) { return -2.0 * y; };
  kinoreach::dopri::Dop853<decltype(rhs)> st(rhs, {1e-12, 1e-12, 0.05});
  st.start(1.0, 1.0, -2.0, 0.0);
  double worst = 0.0;
  while (st.s > 0.0) {
    CHECK(st.step(0.0) == kinoreach::dopri::StepResult::accepted);
    const auto d = st.dense;
    for (double frac : {0.0, 0.3, 0.7, 1.0}) {
      const double s = d.s_old + frac * d.h;
      worst = std::fmax(worst, std::fabs(d(s) - std::exp(2.0 * (1.0 - s))) / std::exp(2.0));
    }
  }
  CHECK(st.s == 0.0);
  CHECK(worst < 1e-11);
  CHECK(near(st.y, std::exp(2.0), 1e-10 * std::exp(2.0)));
  // Brent keeps the end of the final bracket on b's side
  auto step = [](double s) { return s < 0.3 ? -1.0 : 1.0; };
  const double r = kinoreach::dopri::brent(step, 0.0, 1.0, -1.0, 1.0, 1e-14);
  CHECK(r >= 0.3 && r - 0.3 < 1e-13);
  auto cosine = [](double s) { return std::cos(s); };
  const double root = kinoreach::dopri::brent(cosine, 2.0, 1.0, std::cos(2.0), std::cos(1.0), 1e-14);
  CHECK(near(root, 0.5 * std::acos(-1.0), 1e-13) && std::cos(root) >= 0.0);
}

void test_affine_trajectories() {
  const auto x = one_joint();
  const ExtremeOptions opt;
  // λ = 0: dy/ds = −2, y = 1 + 2 (0.9 − s) meets C_u² = 2.25 at s = 0.275
  auto up = kinoreach::backward_extreme(x, 0.9, 1.0, 0.0, 0.0, opt, {}, {}, no_poll);
  CHECK(up.end == End::upper);
  CHECK(near(up.s_end, 0.275, 1e-13));
  CHECK(near(up.y_end, 2.25, 1e-12));
  CHECK(up.s.front() == 0.9 && up.s.back() == up.s_end);
  CHECK(up.s_old.size() + 1 == up.s.size() && up.F.size() == 7 * up.s_old.size());
  // a step ends at the panel boundary 0.3
  bool at_cut = false;
  for (double s : up.s) at_cut = at_cut || s == 0.3;
  CHECK(at_cut);
  // λ = 1: dy/ds = 4, y = 1 − 4 (0.9 − s) meets C_l² = 0 at s = 0.65
  auto lo = kinoreach::backward_extreme(x, 0.9, 1.0, 1.0, 0.0, opt, {}, {}, no_poll);
  CHECK(lo.end == End::lower);
  CHECK(near(lo.s_end, 0.65, 1e-13));
  // λ = 0.5: u = 0.5, y = 1 − (0.9 − s) stays inside down to s = 0 ("start"), or
  // to s_stop = 0.5 ("stop")
  auto st = kinoreach::backward_extreme(x, 0.9, 1.0, 0.5, 0.0, opt, {0.1, 0.2}, {}, no_poll);
  CHECK(st.end == End::start && st.s_end == 0.0 && near(st.y_end, 0.1, 1e-12));
  auto sp = kinoreach::backward_extreme(x, 0.9, 1.0, 0.5, 0.5, opt, {}, {0.7}, no_poll);
  CHECK(sp.end == End::stop && sp.s_end == 0.5 && near(sp.y_end, 0.6, 1e-12));
  // a start on V^u with the flow leaving X (λ = 0: y grows going left): ends at once
  auto at_once = kinoreach::backward_extreme(x, 0.9, 1.5, 0.0, 0.0, opt, {}, {}, no_poll);
  CHECK(at_once.end == End::upper && at_once.s_end == 0.9 && at_once.s.size() == 1);
  CHECK(at_once.s_old.size() == 1);
}

void test_switch_of_the_active_row() {
  // two joints: M = (1, 1 + s), C = g = 0, τ_1 in [−1, 1], τ_2 in [−1.5, 1.5]:
  // D_1 = −1, D_2 = −1.5 / (1 + s), D = D_2 for s > 0.5 and D_1 below
  auto dyn = affine_cache({0, 0, 1, 1, 0, 0, 1, 1, 0, 0, 0, 0},
                          {1, 1, 0, 0, 0, 0, 0, 1, 0, 0, 0, 0}, {0.0, 0.4, 1.0});
  const ClosedFormSet x(dyn, ConstantRows(2, 0, {-1.0, -1.5}, {1.0, 1.5}), 0.0, {10.0, 10.0});
  auto t = kinoreach::backward_extreme(x, 0.9, 1.0, 0.0, 0.0, ExtremeOptions{}, {}, {}, no_poll);
  CHECK(t.end == End::start);
  CHECK(t.n_segments == 2);
  // y = 1 + 3 ln(1.9 / (1 + s)) down to 0.5, then + 2 (0.5 − s)
  const double y_half = 1.0 + 3.0 * std::log(1.9 / 1.5);
  CHECK(near(t.y_end, y_half + 1.0, 1e-9));
  bool at_switch = false;
  for (std::size_t i = 0; i < t.s.size(); ++i) {
    if (std::fabs(t.s[i] - 0.5) < 1e-12) at_switch = near(t.y[i], y_half, 1e-9);
  }
  CHECK(at_switch);
  // the dense output of the step holding s = 0.7
  for (std::size_t i = 0; i + 1 < t.s.size(); ++i) {
    if (t.s[i + 1] <= 0.7 && 0.7 <= t.s[i]) {
      const double y = kinoreach::dopri::DenseStep::eval(t.s_old[i], t.h[i], t.y_old[i],
                                                         &t.F[7 * i], 0.7);
      CHECK(near(y, 1.0 + 3.0 * std::log(1.9 / 1.7), 1e-9));
    }
  }
}

void test_errors_budget_and_poll() {
  const auto x = one_joint();
  const ExtremeOptions opt;
  auto run = [&](double s0, double sd0, double lam, double stop, const ExtremeOptions& o) {
    kinoreach::backward_extreme(x, s0, sd0, lam, stop, o, {}, {}, no_poll);
  };
  CHECK(raises([&] { run(NAN, 1.0, 0.0, 0.0, opt); }, "s0"));
  CHECK(raises([&] { run(1.5, 1.0, 0.0, 0.0, opt); }, "s0"));
  CHECK(raises([&] { run(0.9, -1.0, 0.0, 0.0, opt); }, "sd0"));
  CHECK(raises([&] { run(0.9, 1e200, 0.0, 0.0, opt); }, "sd0"));
  CHECK(raises([&] { run(0.9, 1.0, 1.5, 0.0, opt); }, "lam"));
  CHECK(raises([&] { run(0.9, 1.0, 0.0, 0.9, opt); }, "s_stop"));
  ExtremeOptions bad = opt;
  bad.tol.rtol = 0.0;
  CHECK(raises([&] { run(0.9, 1.0, 0.0, 0.0, bad); }, "options.rtol"));
  CHECK(raises([&] {
    kinoreach::backward_extreme(x, 0.9, 1.0, 0.0, 0.0, opt, {0.5, 0.2}, {}, no_poll);
  }, "grid"));
  CHECK(raises([] { ClosedFormSet(affine_cache({0, 1, 0, 1, 0, 0}, {0, 0, 0, 0, 0, 0},
                                               {0.0, 1.0}),
                                  ConstantRows(1, 0, {-1.0}, {1.0}), 0.0, {-1.0}); },
               "v_max"));
  // the step budget
  ExtremeOptions small = opt;
  small.tol.max_step = 1e-3;
  small.max_steps = 10;
  bool budget = false;
  try {
    run(0.9, 1.0, 0.5, 0.0, small);
  } catch (const kinoreach::IntegrationFailure& e) {
    budget = std::string(e.what()).find("more than 10 steps") != std::string::npos;
  }
  CHECK(budget);
  // a poll that throws abandons the computation
  ExtremeOptions often = opt;
  often.tol.max_step = 1e-3;
  often.poll_every = 4;
  int calls = 0;
  const std::function<void()> poll = [&] {
    if (++calls == 3) throw kinoreach::Interrupted();
  };
  bool interrupted = false;
  try {
    kinoreach::backward_extreme(x, 0.9, 1.0, 0.5, 0.0, often, {}, {}, poll);
  } catch (const kinoreach::Interrupted&) {
    interrupted = true;
  }
  CHECK(interrupted && calls == 3);
}

}  // namespace

int main() {
  test_dense_output_and_brent();
  test_affine_trajectories();
  test_switch_of_the_active_row();
  test_errors_budget_and_poll();
  if (failures) {
    std::fprintf(stderr, "%d check(s) failed\n", failures);
    return 1;
  }
  std::puts("all extreme-trajectory tests passed");
  return 0;
}
