"""Sets, controllers and trajectories robust to a payload whose mass is only known to lie
in a range (kinoreach.model.payload): they hold for every mass in it, checked with the
torques of randomly drawn true masses recomputed by RNEA; the nominal ones of the wrong
end do not hold."""

import numpy as np
import pytest

import kinoreach as kr

#: the tool frame and payload range of each arm (its rated payload at most)
ARMS = {"ur5": ("tool0", (0.0, 5.0)), "ur10": ("tool0", (0.0, 10.0)),
        "panda": ("panda_hand_tcp", (0.0, 3.0))}
COM = (0.0, 0.08, 0.06)  # off the flange axis: the payload loads the wrist joints too
EPS = 1e-3
RNEA_RTOL = 1e-6


def planner_path(robot, seed, m=10):
    """A chord-knot spline through ``m`` waypoints of a smooth random walk inside the
    middle of the joint ranges."""
    rng = np.random.default_rng(seed)
    lo, hi = robot.position_limits
    lo, hi = np.where(np.isfinite(lo), lo, -np.pi), np.where(np.isfinite(hi), hi, np.pi)
    mid, span = 0.5 * (lo + hi), 0.35 * (hi - lo)
    q = mid + rng.uniform(-0.3, 0.3, lo.size) * span
    wp, d = [q], rng.normal(size=lo.size)
    for _ in range(m - 1):
        d = 0.7 * d + 0.3 * rng.normal(size=lo.size)
        q = np.clip(q + 0.25 * d / np.linalg.norm(d), mid - span, mid + span)
        wp.append(q)
    return kr.JointSpline(np.array(wp), knots="chord")


def excess(robot, frame, mass, q, qd, qdd):
    """The largest torque excess over the limits, relative to them, of ``robot``
    carrying ``mass`` kg, by RNEA at the joint states."""
    tau = robot.with_payload(frame, mass, com=COM).inverse_dynamics(q, qd, qdd)
    lo, hi = robot.torque_limits
    return float((np.maximum(tau - hi, lo - tau) / np.maximum(np.abs(lo), np.abs(hi))).max())


@pytest.fixture(scope="module", params=sorted(ARMS))
def case(request):
    """Per arm: the robust problem and set, the two nominal ones, the target."""
    name = request.param
    frame, mass = ARMS[name]
    base = kr.robots.load(name)
    path = planner_path(base, 7)
    problems = {"lo": kr.Problem(base.with_payload(frame, mass[0], com=COM), path),
                "hi": kr.Problem(base.with_payload(frame, mass[1], com=COM), path),
                "rob": kr.Problem(base.with_payload(frame, mass, com=COM), path)}
    cu = float(problems["rob"].velocity_limit([0.9])[0])
    target = kr.Target(0.9, 0.2 * cu, 0.5 * cu)
    sets = {k: kr.reach_avoid_set(p, target, eps=EPS) for k, p in problems.items()}
    return {"name": name, "base": base, "frame": frame, "mass": mass, "path": path,
            "problems": problems, "sets": sets, "target": target}


def test_robust_x_is_both_ends_rows(case):
    """C_u of the robust X is below both nominal C_u, and its torque pairs name the end
    of each row (a pair may join rows of both ends)."""
    p = case["problems"]
    s = np.linspace(0.0, 1.0, 1001)
    cu = {k: p[k].velocity_limit(s) for k in p}
    assert np.all(cu["rob"] <= np.minimum(cu["lo"], cu["hi"]) * (1 + 1e-9))
    lo, hi = p["rob"].robot.payload.labels()
    labels = set(p["rob"].active_constraint(s))
    torque = [lab for lab in labels if lab.startswith("torque[")]
    assert torque and all(f"@{lo}" in lab or f"@{hi}" in lab for lab in torque)
    assert p["rob"].rows.n_torque == 2 * p["rob"].robot.nv


def test_robust_set_lies_inside_both_nominal_sets(case):
    """On a fine grid the robust R_ε is inside the nominal R_ε at m_lo and at m_hi
    (within the integration tolerance), and where its upper boundary is off its own C_u
    it is within ~ε of their intersection."""
    sets, p = case["sets"], case["problems"]
    s_min = max(r.s_min for r in sets.values())
    s = np.linspace(s_min, case["target"].s, 2001)
    up = {k: sets[k].upper(s) for k in sets}
    low = {k: sets[k].lower(s) for k in sets}
    inter_up, inter_low = np.minimum(up["lo"], up["hi"]), np.maximum(low["lo"], low["hi"])
    scale = 1.0 + inter_up
    assert np.all(up["rob"] <= inter_up + 1e-8 * scale)
    assert np.all(low["rob"] >= inter_low - 1e-8 * scale)
    assert np.all(low["rob"] <= up["rob"] + 1e-12)
    off_cu = up["rob"] < p["rob"].velocity_limit(s) * (1 - 1e-6)
    assert off_cu.any()
    gap = (inter_up - up["rob"]) / scale
    assert gap[off_cu].max() < 3 * EPS


def test_binding_ends_are_reported(case):
    """The set says which end bounds its boundaries: shares of each end summing to 1,
    in the summary and in result files."""
    binding = case["sets"]["rob"].payload_binding()
    lo, hi = case["problems"]["rob"].robot.payload.labels()
    for side in ("upper", "lower"):
        shares = binding[side]
        assert set(shares) <= {lo, hi, "joint acceleration", "none"}
        assert sum(shares.values()) == pytest.approx(1.0, abs=1e-3)
    assert case["sets"]["rob"].summary()["payload"] == binding
    assert case["sets"]["lo"].payload_binding() is None
    assert "payload" not in case["sets"]["lo"].summary()
    assert case["problems"]["rob"].describe()["payload"]["mass"] == list(case["mass"])


def test_robust_closed_loop_holds_for_random_true_masses(case):
    """The robust controller from states inside the robust set reaches X_T; the
    torques of the run, recomputed by RNEA with a true mass drawn in the range (the
    controller never told it), stay within the limits. The same states under the
    nominal controller of the light end, carrying the heavy payload, break them."""
    rng = np.random.default_rng(11)
    ras, nominal = case["sets"]["rob"], case["sets"]["lo"]
    lo_m, hi_m = case["mass"]
    controller, wrong = ras.controller(), nominal.controller()
    broke = []
    for _ in range(3):
        s0 = float(rng.uniform(ras.s_min, 0.5))
        a, b = ras.lower([s0])[0], ras.upper([s0])[0]
        x0 = [s0, float(a + rng.uniform(0.2, 0.8) * (b - a))]
        run = kr.simulate(ras.problem, controller, x0, case["target"])
        assert run.reached, run.status
        for m in rng.uniform(lo_m, hi_m, 3):
            assert excess(case["base"], case["frame"], m, run.q, run.dq, run.ddq) <= RNEA_RTOL
        assert excess(case["base"], case["frame"], lo_m, run.q, run.dq, run.ddq) <= RNEA_RTOL
        assert excess(case["base"], case["frame"], hi_m, run.q, run.dq, run.ddq) <= RNEA_RTOL
        bad = kr.simulate(nominal.problem, wrong, x0, case["target"])
        broke.append(excess(case["base"], case["frame"], hi_m, bad.q, bad.dq, bad.ddq))
    assert max(broke) > 1e-2, broke


def test_robust_time_optimal_holds_for_20_masses(case):
    """A robust fastest trajectory rest to rest holds the torque limits for 20 random
    masses in the range (RNEA); the nominal ones break them at the other end. Its
    duration is at least each nominal one: the robust set lies inside both."""
    rng = np.random.default_rng(5)
    lo_m, hi_m = case["mass"]
    traj = {k: kr.time_optimal(p) for k, p in case["problems"].items()}
    d = traj["rob"].sample(2e-3)
    for m in [lo_m, hi_m, *rng.uniform(lo_m, hi_m, 18)]:
        assert excess(case["base"], case["frame"], m, d["q"], d["qd"], d["qdd"]) <= RNEA_RTOL
    d_lo = traj["lo"].sample(2e-3)
    assert excess(case["base"], case["frame"], hi_m, d_lo["q"], d_lo["qd"], d_lo["qdd"]) > 1e-2
    T = {k: t.duration for k, t in traj.items()}
    assert T["rob"] >= max(T["lo"], T["hi"]) * (1 - 1e-6)


def test_both_ends_matter_the_heavy_nominal_breaks_at_the_light_end():
    """On this UR5 spline the fastest trajectory planned for the heaviest payload
    breaks the torque limits when the gripper is empty (the payload's gravity helped a
    joint); the robust one holds at both ends and in between."""
    frame, (lo_m, hi_m) = ARMS["ur5"]
    base = kr.robots.load("ur5")
    path = planner_path(base, 5)
    heavy = kr.time_optimal(kr.Problem(base.with_payload(frame, hi_m, com=COM), path))
    robust = kr.time_optimal(kr.Problem(base.with_payload(frame, (lo_m, hi_m), com=COM), path))
    d_h, d_r = heavy.sample(2e-3), robust.sample(2e-3)
    assert excess(base, frame, lo_m, d_h["q"], d_h["qd"], d_h["qdd"]) > 1e-2
    for m in np.linspace(lo_m, hi_m, 6):
        assert excess(base, frame, m, d_r["q"], d_r["qd"], d_r["qdd"]) <= RNEA_RTOL
    assert robust.duration >= heavy.duration * (1 - 1e-9)


def test_every_row_a_trajectory_is_checked_against_holds_both_ends(case):
    """What verify and the closed loop's check read (xset.rows.row_values): the torque
    rows of both ends, equal to RNEA's with each end's payload, named with their end."""
    from kinoreach.xset.rows import row_name, row_values

    problem = case["problems"]["rob"]
    s = np.linspace(0.05, 0.95, 7)
    sd, sdd = np.full(7, 0.8), np.linspace(-2.0, 2.0, 7)
    smp = problem.sample(s)
    value, lo, hi = row_values(problem.rows, smp, sd, sdd)
    nv = problem.robot.nv
    qd, qdd = smp.dq * sd[:, None], smp.dq * sdd[:, None] + smp.ddq * (sd * sd)[:, None]
    for k, m in enumerate(case["mass"]):
        tau = case["base"].with_payload(case["frame"], m, com=COM).inverse_dynamics(smp.q, qd, qdd)
        assert np.allclose(value[:, k * nv:(k + 1) * nv], tau, rtol=1e-8, atol=1e-8)
    labels = problem.robot.payload.labels()
    assert row_name(problem.rows, nv + 1, problem.robot.joint_names, labels) == \
        f"torque of {problem.robot.joint_names[1]} at {labels[1]}"
    assert lo.shape == value.shape == hi.shape
