"""kinoreach.plan.chain: sets composed backward along segments and roadmaps.

Planar 2R arm, joint-space lines. The collinear pieces q_a -> q_b -> q_c give closed
forms: the tangent ratio is |q_c - q_b| / |q_b - q_a|, and the two pieces together are
the single line q_a -> q_c, whose fastest rest-to-rest trajectory the chain must
reproduce. Closed loops are checked with Pinocchio's RNEA on their own q, dq, ddq.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import kinoreach as kr
from kinoreach.plan.chain import Roadmap, simulate_chain

QA, QC, QD = np.array([0.3, 0.2]), np.array([1.4, -0.9]), np.array([0.6, -1.5])
FRAC = 0.4
QB = QA + FRAC * (QC - QA)  # on the segment from q_a to q_c
REST = kr.Target(1.0, 0.0, 0.0)
EPS = 0.01


@pytest.fixture(scope="module")
def robot():
    return kr.robots.planar2r(lengths=(1.0, 0.8), torque_limits=(30.0, 12.0))


def line(robot, a, b):
    return kr.Problem(robot, kr.JointLine(a, b), joint_velocity_limits=None)


@pytest.fixture(scope="module")
def three(robot):
    """q_a -> q_b (smooth) q_b -> q_c (corner) q_c -> q_d, to rest at q_d."""
    return kr.chain([line(robot, QA, QB), line(robot, QB, QC), line(robot, QC, QD)], REST,
                    eps=EPS)


def test_kinds_and_smooth_window_closed_form(three):
    assert three.kinds == ("smooth", "corner")
    smooth, corner = three.junctions
    ratio = (1 - FRAC) / FRAC  # |q_c - q_b| / |q_b - q_a| for collinear lines
    assert smooth.ratio == pytest.approx(ratio, rel=1e-14)
    nxt = three.sets[1]
    z_l, z_u = float(nxt.lower(0.0)[0]), float(nxt.upper(0.0)[0])
    assert z_u > 1.0  # a real window, not the rest state
    np.testing.assert_allclose(smooth.window, (ratio * z_l, ratio * z_u), rtol=1e-14, atol=0)
    assert corner.window == (0.0, 0.0)
    # each segment's target is its junction window at s = 1
    for ras, j in zip(three.sets[:-1], three.junctions):
        assert (ras.target.s, ras.target.sd_min, ras.target.sd_max) == (1.0, *j.window)
    assert three.sets[-1].target == REST
    # the window lies in X of the segment before: r C_u^{k+1}(0) = C_u^k(1) here
    c_u = three.problems[0].velocity_limit([1.0])[0]
    assert smooth.window[1] <= c_u
    assert three.problems[1].velocity_limit([0.0])[0] * ratio == pytest.approx(c_u, rel=1e-9)


def test_two_collinear_pieces_equal_the_whole_line(robot):
    """The chain q_a -> q_b -> q_c and the line q_a -> q_c: the same rest-to-rest
    fastest duration, and the smooth window is the line's set at s = FRAC in the
    units of the first piece (ṡ_piece = ṡ_line / FRAC)."""
    whole = kr.reach_avoid_set(line(robot, QA, QC), REST, EPS)
    cs = kr.chain([line(robot, QA, QB), line(robot, QB, QC)], REST, eps=EPS)
    fast = cs.fastest([0.0, 0.0])
    assert fast.duration == pytest.approx(whole.fastest([0.0, 0.0]).duration, rel=1e-8)
    assert cs.windows[0][1] == pytest.approx(whole.upper(FRAC)[0] / FRAC, rel=1e-6)
    # q(t) of the chain is the line's: q_b at the junction time
    np.testing.assert_allclose(fast([fast.offsets[1]])[0], QB, atol=1e-12)
    np.testing.assert_allclose(fast([fast.duration])[0], QC, atol=1e-9)


def test_ur5_halves_of_the_paper_path():
    """The UR5 path of Section VI cut at s = 1/2: one smooth junction with r = 1, the
    window is the whole line's set at s = 1/2 in the half's units (×2), and the fastest
    and closed-loop motions cross it within the torque limits."""
    ur5 = kr.robots.ur5()
    q0 = np.array([np.pi / 2, np.pi / 2, np.pi / 3, 2 * np.pi / 3, -np.pi / 2, -np.pi / 3])
    q1 = np.zeros(6)
    qm = 0.5 * (q0 + q1)
    whole = kr.reach_avoid_set(line(ur5, q0, q1), REST, EPS)
    cs = kr.chain([line(ur5, q0, qm), line(ur5, qm, q1)], REST, eps=EPS)
    assert cs.kinds == ("smooth",) and cs.junctions[0].ratio == pytest.approx(1.0, rel=1e-14)
    assert cs.windows[0][1] == pytest.approx(2.0 * whole.upper(0.5)[0], rel=1e-6)
    assert cs.fastest([0.0, 0.0]).duration == pytest.approx(
        whole.fastest([0.0, 0.0]).duration, rel=1e-8)
    res = simulate_chain(cs, [0.2, 0.5 * cs.sets[0].upper(0.2)[0]])
    assert res.reached, res.status
    for run in res.runs:
        _rnea_check(ur5, run)


def test_chained_controller_is_each_segments_theorem1_law(three):
    ctrl = three.controller()
    s, sd = np.linspace(0.05, 0.95, 7), np.linspace(0.5, 3.0, 7)
    for k, ras in enumerate(three.sets):
        np.testing.assert_array_equal(ctrl(k, s, sd), ras.controller()(s, sd))
    assert ctrl.to_next(0, 3.0) == pytest.approx(3.0 / three.junctions[0].ratio, rel=1e-15)
    assert ctrl.to_next(1, 1e-7) == 0.0


def test_readme_example_runs():
    from pathlib import Path

    text = (Path(__file__).parents[2] / "README.md").read_text()
    sec = text[text.index("## Chains and roadmaps"):]
    code = sec[sec.index("```python") + 9:]
    code = code[:code.index("```")]
    env: dict = {}
    exec(compile(code, "README.md", "exec"), env)
    assert env["run"].reached and env["report"].fastest.nodes == ("A", "D")
    assert env["fast"].duration == pytest.approx(1.1673409, rel=1e-6)


def _rnea_check(robot, run):
    data = robot.model.createData()
    tau = np.array([pin.rnea(robot.model, data, q, dq, ddq)
                    for q, dq, ddq in zip(run.q, run.dq, run.ddq)])
    np.testing.assert_allclose(tau, run.tau, atol=1e-8 * np.abs(run.tau_max).max())
    lo, hi = robot.torque_limits
    scale = np.abs(hi).max()
    assert np.all(tau <= hi + 1e-6 * scale) and np.all(tau >= lo - 1e-6 * scale)


def test_closed_loops_cross_the_junctions(robot, three):
    rng = np.random.default_rng(3)
    ras0 = three.sets[0]
    for k in range(5):
        s0 = rng.uniform(0.0, 0.8)
        lo, up = ras0.lower(s0)[0], ras0.upper(s0)[0]
        sd0 = lo + [0.0, 0.999999, 0.5][k % 3] * (up - lo) if k < 3 else \
            lo + rng.uniform() * (up - lo)
        res = simulate_chain(three, [s0, sd0])
        assert res.reached, (s0, sd0, res.status)
        assert len(res.runs) == 3 and res.t_final > 0
        smooth, corner = res.runs[0], res.runs[1]
        # q and q̇ continuous across the smooth junction; rest at the corner
        np.testing.assert_allclose(res.runs[1].q[0], smooth.q[-1], atol=1e-12)
        np.testing.assert_allclose(res.runs[1].dq[0], smooth.dq[-1],
                                   rtol=1e-5, atol=1e-6)
        assert np.linalg.norm(corner.dq[-1]) < 1e-5 and res.junction_speeds[1] == 0.0
        assert np.all(res.runs[2].dq[0] == 0.0)
        final = res.runs[-1]
        assert final.s[-1] == pytest.approx(1.0, abs=1e-12) and final.sd[-1] < 1e-5
        np.testing.assert_allclose(final.q[-1], QD, atol=1e-9)
        for run in res.runs:
            _rnea_check(robot, run)


def test_fastest_beats_the_closed_loop(three):
    x0 = [0.1, 0.5 * three.sets[0].upper(0.1)[0]]
    fast = three.fastest(x0)
    res = simulate_chain(three, x0)
    assert res.reached
    assert fast.duration < res.t_final
    assert fast.duration == pytest.approx(fast.durations.sum(), rel=1e-15)
    # each later segment starts where the earlier one ended, in its own units
    sd_end = fast.segments[0].sd([fast.segments[0].duration])[0]
    assert fast.segments[1].sd([0.0])[0] == pytest.approx(sd_end / three.junctions[0].ratio,
                                                          rel=1e-9)


def test_state_outside_the_first_set_fails(three):
    s0 = 0.5
    above = 1.01 * three.sets[0].upper(s0)[0]
    assert not three.contains([s0, above])
    with pytest.raises(kr.InfeasibleError, match="x0"):
        three.fastest([s0, above])


def test_segments_that_do_not_join_are_refused(robot):
    with pytest.raises(kr.InvalidInputError, match=r"problems\[0\]") as err:
        kr.chain([line(robot, QA, QB), line(robot, QC, QD)], REST)
    assert err.value.field == "problems[0]"


def test_empty_corner_window_is_infeasible(robot):
    """A corner needs rest; the next segment then must reach a fast target from rest.
    Its set's start slice excludes 0, so the junction is infeasible."""
    nxt = line(robot, QC, QD)
    c_u = nxt.velocity_limit([1.0])[0]
    fast_target = kr.Target(1.0, 0.98 * c_u, c_u)
    ras = kr.reach_avoid_set(nxt, fast_target, EPS)
    assert ras.s_min > 0 or ras.lower(0.0)[0] > 0  # no start from rest
    with pytest.raises(kr.InfeasibleError, match=r"junctions\[0\]"):
        kr.chain([line(robot, QB, QC), nxt], fast_target)


# ------------------------------------------------------------------ roadmaps
NODES = {"A": QA, "B": QB, "C": QC, "D": QD}


def edges():
    # A, B, C collinear: A->B->C is smooth at B; B->D and C->D turn corners
    pairs = [("A", "B"), ("B", "C"), ("C", "D"), ("B", "D"), ("A", "D")]
    return [(a, b, kr.JointLine(NODES[a], NODES[b])) for a, b in pairs]


@pytest.fixture(scope="module")
def speeds(robot):
    """C_u(1) of each edge into D."""
    return {i: line(robot, NODES[a], NODES[b]).velocity_limit([1.0])[0]
            for i, (a, b, _) in enumerate(edges()) if b == "D"}


def test_roadmap_routes(robot, speeds):
    # pass D at a speed edge 4 (A->D, the longest) cannot have: C_u^4(1) < 5.5
    assert speeds[4] < 5.5 < min(speeds[2], speeds[3])
    goal = kr.Target(1.0, 5.5, 6.0)
    plan = Roadmap(NODES, edges()).plan(robot, "D", goal, eps=EPS)
    report = plan.routes("A", [0.0, 0.0])
    got = {r.edges for r in report.routes}
    assert got == {(0, 1, 2), (0, 3)}
    excluded = dict(report.excluded)
    assert set(excluded) == {(4,)} and "velocity limit" in excluded[(4,)]
    durations = [r.duration for r in report.routes]
    assert report.fastest.duration == min(durations) and durations == sorted(durations)
    assert report.fastest.nodes[0] == "A" and report.fastest.nodes[-1] == "D"
    # durations against independent chains of the same edges
    for r in report.routes:
        probs = [line(robot, NODES[plan.roadmap.edges[i][0]], NODES[plan.roadmap.edges[i][1]])
                 for i in r.edges]
        cs = kr.chain(probs, goal, eps=EPS)
        assert r.duration == pytest.approx(cs.fastest([0.0, 0.0]).duration, rel=1e-12)
        assert cs.kinds == r.chainset.kinds
        assert [j.index for j in r.chainset.junctions] == list(range(len(r.edges) - 1))
    # the set of edge 0 depends on its successor: a stop at B (corner to D) or not
    stop_b, through_b = plan.sets[(0, 3)], plan.sets[(0, 1, 2)]
    assert stop_b.target.sd_max == 0.0 and through_b.target.sd_max > 1.0


def test_roadmap_fast_start_excludes_the_route_that_must_stop(robot):
    plan = Roadmap(NODES, edges()).plan(robot, "D", REST, eps=EPS)
    z_stop = plan.sets[(0, 3)].upper(0.0)[0]
    z_through = plan.sets[(0, 1, 2)].upper(0.0)[0]
    assert z_through > z_stop
    x0 = [0.0, 0.5 * (z_stop + z_through)]  # too fast to stop at B
    report = plan.routes("A", x0)
    assert [r.edges for r in report.routes] == [(0, 1, 2)]
    assert (0, 3) in dict(report.excluded)
    # at rest every route is reachable, the fastest is the smallest duration
    rest = plan.routes("A")
    assert len(rest.routes) == 3
    assert rest.fastest.duration == min(r.duration for r in rest.routes)


def test_roadmap_refuses_cycles_and_bad_edges(robot):
    cyc = [*edges(), ("C", "B", kr.JointLine(QC, QB))]
    with pytest.raises(kr.InvalidInputError, match="cycle"):
        Roadmap(NODES, cyc).plan(robot, "D", REST)
    # a cycle no route to the goal passes, and edges out of the goal, are ignored
    far = {**NODES, "E": np.array([0.0, 1.0]), "F": np.array([0.5, 1.0])}
    extra = [("E", "F", kr.JointLine(far["E"], far["F"])),
             ("F", "E", kr.JointLine(far["F"], far["E"])),
             ("D", "A", kr.JointLine(QD, QA))]
    routes = Roadmap(far, [*edges(), *extra]).suffixes("D")
    assert sorted(r for rs in routes.values() for r in rs if r[0] == 0) == [(0, 1, 2), (0, 3)]
    assert set(routes) == {0, 1, 2, 3, 4}
    bad = [("A", "C", kr.JointLine(QA, QD))]
    with pytest.raises(kr.InvalidInputError, match=r"edges\[0\]"):
        Roadmap(NODES, bad)
