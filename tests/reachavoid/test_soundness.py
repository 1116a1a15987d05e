"""Soundness by simulation over random planar arms, paths and targets (hypothesis)."""

import numpy as np
from hypothesis import assume, example, given
from hypothesis import strategies as st

import kinoreach as kr
from helpers import check_sound

angles = st.floats(-2.5, 2.5).map(lambda x: round(x, 3))
unit = st.floats(0.0, 1.0).map(lambda x: round(x, 3))


@st.composite
def cases(draw):
    """Plain numbers (so a falsifying example can be replayed by hand)."""
    return dict(
        lengths=(draw(st.sampled_from([0.4, 0.7, 1.0, 1.2])), draw(st.sampled_from([0.3, 0.6, 1.0]))),
        masses=(draw(st.sampled_from([0.5, 1.0, 3.0])), draw(st.sampled_from([0.3, 1.0, 2.0]))),
        gravity=draw(st.booleans()),
        torque=(draw(st.sampled_from([15.0, 30.0, 60.0])), draw(st.sampled_from([5.0, 12.0, 25.0]))),
        waypoints=[(draw(angles), draw(angles)) for _ in range(draw(st.integers(2, 4)))],
        c=draw(st.floats(0.3, 1.0).map(lambda x: round(x, 3))),
        f1=draw(unit) * 0.7, f2=0.1 + 0.9 * draw(unit))


def build(case):
    robot = kr.robots.planar2r(lengths=case["lengths"], masses=case["masses"],
                               gravity=case["gravity"], torque_limits=case["torque"])
    wp = case["waypoints"]
    path = kr.JointLine(*wp) if len(wp) == 2 else kr.JointSpline(wp)
    problem = kr.Problem(robot, path, alpha0=0.2, joint_velocity_limits=None)
    c_l, c_u = (v[0] for v in problem.constraint_bounds([case["c"]]))
    if not (np.isfinite(c_u) and c_u - c_l > 0.1):
        raise kr.InfeasibleError("target slice too thin for this test")
    sd_min = c_l + case["f1"] * (c_u - c_l)
    target = kr.Target(case["c"], sd_min, sd_min + case["f2"] * (c_u - sd_min))
    return problem, target, kr.reach_avoid_set(problem, target, eps=1e-3)


@given(case=cases(), seed=st.integers(0, 2 ** 16))
# found by hypothesis: a joint that takes over D inside one integration step next to a
# zero-inertia point (missed by the switch event alone); a target at the end of the
# path on V^u, where C_u(1) = 3.4e8 and the flow leaves X at once; a switch of the
# active joint exactly at s = 0
@example(case=dict(lengths=(1.0, 0.3), masses=(1.0, 0.3), gravity=False, torque=(15.0, 5.0),
                   waypoints=[(0.75, -2.0), (0.0, 1.0), (0.0, 0.0)], c=0.375, f1=0.0, f2=1.0),
         seed=0)
@example(case=dict(lengths=(0.4, 0.3), masses=(0.5, 1.0), gravity=False, torque=(15.0, 5.0),
                   waypoints=[(0.0, 1.0), (1.0, 1.0), (0.0, 0.0)], c=1.0, f1=0.0, f2=1.0),
         seed=0)
@example(case=dict(lengths=(0.4, 0.3), masses=(0.5, 0.3), gravity=False, torque=(15.0, 5.0),
                   waypoints=[(0.0, 0.0), (0.0, 1.0)], c=1.0, f1=0.0, f2=0.1), seed=0)
def test_states_of_the_set_reach_the_target_and_states_above_cannot(case, seed):
    try:
        problem, target, ras = build(case)
    except (kr.AssumptionError, kr.InfeasibleError):
        assume(False)
        return
    check_sound(problem, ras, n_states=4, seed=seed)
    # a clear margin above Z_u: even full deceleration cannot reach X_T
    rng = np.random.default_rng(seed)
    s = np.linspace(ras.s_min, target.s, 60)[1:-5]
    c_u, z_u = problem.velocity_limit(s), ras.upper(s)
    margin = 0.05 * c_u + 10 * ras.eps
    room = np.flatnonzero(c_u - z_u > 2 * margin)
    for k in rng.choice(room, size=min(3, room.size), replace=False) if room.size else []:
        tr = kr.simulate(problem, kr.ConstantController(0.0), [s[k], z_u[k] + margin[k]], target)
        assert not tr.reached, (s[k], z_u[k] + margin[k], tr.status)
        assert tr.status in ("left_upper", "missed")
