"""Trajectories in the product (issue #12): the set's methods, the closed loop as a
PathTrajectory, the [trajectory] section of problem files and the ROS 2 exports."""

import csv
import json

import numpy as np
import pytest

import kinoreach as kr
from helpers import PLANAR2R_PROBLEM
from kinoreach.app.cli import main
from kinoreach.io.problem_file import build, parse_problem

GOOD = PLANAR2R_PROBLEM
NO_X0 = GOOD.replace("x0 = [0.1, 3.0]\n", "")
X0 = [0.1, 3.0]


def with_trajectory(body, base=GOOD):
    return base + "[trajectory]\n" + body + "\n"


@pytest.fixture(scope="module")
def ras():
    import tomllib

    built = build(parse_problem(tomllib.loads(GOOD)))
    return kr.reach_avoid_set(built.problem, built.target, built.eps, options=built.options,
                              n_scan=built.n_scan)


@pytest.fixture(scope="module")
def fastest(ras):
    return ras.fastest(X0)


def solve(tmp_path, capsys, text, out="o", name="p.toml"):
    f = tmp_path / name
    f.write_text(text)
    code = main(["solve", str(f), "--out", str(tmp_path / out), "--json", "--no-figures"])
    captured = capsys.readouterr()
    summary = json.loads(captured.out) if captured.out.strip() else None
    return code, summary, captured.err


def times_of(path):
    return kr.read_joint_trajectory(path)["t"]


# ------------------------------------------------------------------ the set's methods
def test_set_methods_are_the_trajectory_functions(ras, fastest):
    import kinoreach.motion.profiles as trj

    assert fastest.duration == trj.fastest(ras, X0).duration
    lo, hi = ras.duration_range(X0)
    assert lo == pytest.approx(fastest.duration, rel=1e-12)
    T = 1.5 * fastest.duration
    assert T < hi
    assert ras.trajectory(X0, duration=T).duration == pytest.approx(T, rel=1e-6)
    with pytest.raises(kr.InfeasibleError, match="duration"):
        ras.trajectory(X0, duration=0.5 * fastest.duration)


# ------------------------------------------------------------- [trajectory] kinds
def test_fastest_kind_exports_the_fastest_trajectory(tmp_path, capsys, ras, fastest):
    code, summary, err = solve(tmp_path, capsys, with_trajectory('kind = "fastest"'))
    assert code == 0, err
    out = tmp_path / "o"
    assert "closed_loop" not in summary  # kind "fastest" runs no closed loop
    assert summary["trajectory"]["kind"] == "fastest"
    assert summary["trajectory"]["x0"] == X0 and summary["trajectory"]["x0_from"] == "simulate.x0"
    assert abs(summary["trajectory"]["duration_s"] - fastest.duration) <= 1e-9
    for name in ("joint_trajectory.json", "joint_trajectory.yaml"):
        jt = kr.read_joint_trajectory(out / name)
        t = jt["t"]
        assert abs(t[-1] - fastest.duration) <= 1e-9, name
        assert np.all(np.diff(t) > 0), name
        assert t[1] - t[0] == pytest.approx(1 / 200, abs=1e-9)  # dt = 1 / simulate.rate
        assert jt["joint_names"] == ras.problem.robot.joint_names
        # the file's states are the library's trajectory at the file's times
        assert np.allclose(jt["positions"], fastest(t), atol=1e-9)
        assert np.allclose(jt["velocities"], fastest(t, 1), atol=1e-7)
        assert np.allclose(jt["positions"][-1], ras.problem.path.q([0.6])[0], atol=1e-9)
    doc = json.loads((out / "result.json").read_text())
    assert doc["trajectory"]["kind"] == "fastest" and "closed_loop" not in doc
    rows = list(csv.reader((out / "trajectory.csv").open()))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    assert header[:5] == ["t", "s", "sd", "sdd", "lambda"]
    assert data[-1, 0] == pytest.approx(fastest.duration, abs=1e-9)
    # the fastest trajectory starts below Z_u with full acceleration: lambda = 1
    assert data[0, 4] == pytest.approx(1.0, abs=1e-9)
    assert np.all((data[:, 4] >= 0) & (data[:, 4] <= 1))


def test_duration_kind_takes_the_asked_duration(tmp_path, capsys, fastest):
    T = 1.5 * fastest.duration
    code, summary, err = solve(tmp_path, capsys,
                               with_trajectory(f'kind = "duration"\nduration = {T!r}\ndt = 0.002'))
    assert code == 0, err
    assert summary["trajectory"]["duration_s"] == pytest.approx(T, abs=1e-6)
    for name in ("joint_trajectory.json", "joint_trajectory.yaml"):
        t = times_of(tmp_path / "o" / name)
        assert abs(t[-1] - T) <= 1e-6 and np.all(np.diff(t) > 0)
        assert t[1] - t[0] == pytest.approx(0.002, abs=1e-9)


def test_duration_outside_the_range_is_infeasible(tmp_path, capsys, fastest):
    T = 0.5 * fastest.duration
    code, _, err = solve(tmp_path, capsys, with_trajectory(f'kind = "duration"\nduration = {T!r}'))
    assert code == 3, err
    assert "trajectory.duration" in err and "outside the range" in err


def test_trajectory_x0_and_rest_default(tmp_path, capsys, ras):
    code, summary, err = solve(tmp_path, capsys,
                               with_trajectory('kind = "fastest"\nx0 = [0.2, 3.5]'))
    assert code == 0, err
    assert summary["trajectory"]["x0"] == [0.2, 3.5]
    assert summary["trajectory"]["duration_s"] == pytest.approx(
        ras.fastest([0.2, 3.5]).duration, abs=1e-9)
    # no x0 anywhere: rest at s = 0, which is in this set only if Z_l(0) = 0
    at_rest = bool(ras.contains(0.0, 0.0)[0])
    code, summary, err = solve(tmp_path, capsys, with_trajectory('kind = "fastest"', NO_X0),
                               out="rest")
    if at_rest:
        assert code == 0 and summary["trajectory"]["x0_from"].startswith("default"), err
    else:
        assert code == 3 and "trajectory.x0" in err and "the default" in err
    code, _, err = solve(tmp_path, capsys, with_trajectory('kind = "fastest"\nx0 = [0.1, 50.0]'),
                         out="far")
    assert code == 3 and "trajectory.x0: [0.1, 50.0] is outside R_eps" in err


BAD = [
    ("trajectory.kind", 'kind = "slowest"'),
    ("trajectory.duration", 'kind = "duration"'),
    ("trajectory.kind", "duration = 1.0"),
    ("trajectory.duration", 'kind = "fastest"\nduration = 1.0'),
    ("trajectory.duration", 'kind = "duration"\nduration = -1.0'),
    ("trajectory.dt", 'kind = "fastest"\ndt = 0'),
    ("trajectory.x0", 'kind = "fastest"\nx0 = [0.7, 1.0]'),
    ("trajectory.colour", 'kind = "fastest"\ncolour = 1'),
]


@pytest.mark.parametrize("field, body", BAD, ids=[f"{b[0]}-{i}" for i, b in enumerate(BAD)])
def test_bad_trajectory_section_is_exit_2_naming_the_field(tmp_path, capsys, field, body):
    f = tmp_path / "bad.toml"
    f.write_text(with_trajectory(body))
    for command in (["check", str(f)], ["solve", str(f), "--out", str(tmp_path / "o")]):
        code = main(command)
        err = capsys.readouterr().err
        assert code == 2, err
        assert f"{f}: {field}" in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "o").exists()  # refused before any output


def test_too_many_samples_is_exit_2_naming_dt(tmp_path, capsys):
    code, _, err = solve(tmp_path, capsys, with_trajectory('kind = "fastest"\ndt = 1e-9'))
    assert code == 2 and "trajectory.dt" in err


# ---------------------------------------------------- theorem1, the old behaviour
def test_simulate_only_is_theorem1_with_its_closed_loop_exported(tmp_path, capsys):
    code, summary, err = solve(tmp_path, capsys, GOOD)
    assert code == 0, err
    assert summary["closed_loop"]["status"] == "reached"
    assert summary["trajectory"]["kind"] == "theorem1"
    t_final = summary["closed_loop"]["time_to_target_s"]
    assert summary["trajectory"]["duration_s"] == t_final
    rows = list(csv.reader((tmp_path / "o" / "trajectory.csv").open()))
    t_csv = np.array([float(r[0]) for r in rows[1:]])
    for name in ("joint_trajectory.json", "joint_trajectory.yaml"):
        t = times_of(tmp_path / "o" / name)
        assert abs(t[-1] - t_final) <= 1e-9 and np.all(np.diff(t) > 0)
        n = min(t.size, t_csv.size) - 1  # the same 200 Hz grid (but the very end)
        assert np.allclose(t[:n], t_csv[:n], atol=1e-9)
    # and [trajectory] kind = "theorem1" says the same explicitly
    code, again, err = solve(tmp_path, capsys, with_trajectory('kind = "theorem1"'), out="o2")
    assert code == 0, err
    assert again["trajectory"] == summary["trajectory"]


def test_theorem1_miss_is_exit_4_and_exports_no_joint_trajectory(tmp_path, capsys, monkeypatch):
    import kinoreach.reachavoid.set as rset

    monkeypatch.setattr(rset.ReachAvoidSet, "controller",
                        lambda self, *a, **k: kr.ConstantController(1.0))  # full throttle
    code, summary, err = solve(tmp_path, capsys, GOOD)
    assert code == 4, err
    assert summary["closed_loop"]["status"] != "reached"
    assert summary["trajectory"]["exported"] is False
    out = tmp_path / "o"
    assert (out / "trajectory.csv").exists()
    assert not (out / "joint_trajectory.json").exists()


# ------------------------------------------------------- outputs and stale files
def test_rerun_with_another_kind_removes_no_user_file(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    (out / "fastest.csv").write_text("my own fastest.csv")  # a name kinoreach may use
    code, _, err = solve(tmp_path, capsys, with_trajectory('kind = "fastest"'))
    assert code == 0, err
    assert (out / "joint_trajectory.json").exists()
    first = (out / "joint_trajectory.json").read_text()
    code, _, err = solve(tmp_path, capsys, GOOD)  # theorem1: rewrites the exports
    assert code == 0, err
    assert (out / "joint_trajectory.json").read_text() != first
    code, _, err = solve(tmp_path, capsys, NO_X0)  # no trajectory: its files are stale
    assert code == 0, err
    for name in ("trajectory.csv", "joint_trajectory.json", "joint_trajectory.yaml"):
        assert not (out / name).exists(), name
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "fastest.csv").read_text() == "my own fastest.csv"
    manifest = json.loads((out / ".kinoreach-manifest.json").read_text())["files"]
    assert "fastest.csv" not in manifest and "joint_trajectory.yaml" not in manifest


def test_a_users_joint_trajectory_file_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "joint_trajectory.yaml").write_text("mine")
    code, _, err = solve(tmp_path, capsys, with_trajectory('kind = "fastest"'))
    assert code == 2 and "was not written by kinoreach" in err
    assert (out / "joint_trajectory.yaml").read_text() == "mine"
    assert not (out / "result.json").exists()  # refused before writing anything


def test_figures_show_the_chosen_trajectory(tmp_path, fastest, ras):
    from kinoreach.io import plot

    fig = plot.time_histories(fastest)
    t_line = fig.axes[0].lines[0].get_xdata()
    assert t_line[0] == 0.0 and t_line[-1] == pytest.approx(fastest.duration, abs=1e-12)
    s_line = fig.axes[0].lines[0].get_ydata()
    assert s_line[-1] == pytest.approx(0.6, abs=1e-12)
    pp = plot.phase_plane(ras, fastest, label="fastest")
    labels = [line.get_label() for line in pp.axes[0].lines]
    assert "fastest" in labels
    fig.savefig(tmp_path / "h.png", dpi=30)
    pp.savefig(tmp_path / "p.png", dpi=30)


def test_limit_curves_do_not_rename_the_trajectory():
    """With extra limit curves (a kinetic-energy cap) the trajectory keeps its own
    legend label: the curves' labels once reused the name of the ``label`` argument."""
    from importlib import resources

    from kinoreach.io import plot
    from kinoreach.io.problem_file import load_problem_file

    with resources.as_file(resources.files("kinoreach") / "data" / "planar2r.toml") as f:
        built = build(load_problem_file(f))
    ras = kr.reach_avoid_set(built.problem, built.target, built.eps)
    assert len(built.problem.limit_curves(np.linspace(0, 1, 5))) > 1
    run = kr.simulate(built.problem, ras.controller(), [0.1, 0.5], built.target)
    for fig in (plot.phase_plane(ras, run), plot.triptych(ras, run)):
        labels = [line.get_label() for line in fig.axes[-1].lines]
        assert labels.count("kinetic energy") == 1 and "closed loop" in labels
    labels = [line.get_label() for line in plot.phase_plane(ras, run.path_trajectory(),
                                                            label="fastest").axes[0].lines]
    assert labels.count("kinetic energy") == 1 and "fastest" in labels


# ------------------------------------------------------ the closed loop as a PathTrajectory
def test_closed_loop_is_a_path_trajectory(ras):
    problem, target = ras.problem, ras.target
    run = kr.simulate(problem, ras.controller(), X0, target, dt=1 / 200)
    traj = run.path_trajectory()
    assert isinstance(traj, kr.PathTrajectory)
    assert traj.duration == run.t_final
    assert np.abs(traj(run.t) - run.q).max() <= 1e-9
    assert np.abs(traj(run.t, 1) - run.dq).max() <= 1e-9
    assert np.abs(traj.torque(run.t) - run.tau).max() <= 1e-9 * max(np.abs(run.tau).max(), 1)
    # between the samples: the same run sampled 10x finer (one integration, the dense
    # output sampled at other times) is an independent check of the interpolant
    fine = kr.simulate(problem, ras.controller(), X0, target, dt=1 / 2000)
    inside = fine.t <= run.t[-1]
    assert np.abs(traj(fine.t[inside]) - fine.q[inside]).max() <= 1e-6
    jt = traj.to_joint_trajectory(1 / 200)
    ns = [p["time_from_start"]["sec"] * 10**9 + p["time_from_start"]["nanosec"]
          for p in jt["points"]]
    assert np.all(np.diff(ns) > 0) and abs(ns[-1] * 1e-9 - run.t_final) <= 1e-9


def test_a_one_sample_run_is_no_trajectory(ras):
    run = kr.simulate(ras.problem, kr.ConstantController(1.0), X0, ras.target, dt=1 / 200)
    short = type(run)(**{**run.__dict__, "t": run.t[:1], "s": run.s[:1], "sd": run.sd[:1],
                         "sdd": run.sdd[:1]})
    with pytest.raises(kr.InvalidInputError, match="t: the run has 1 sample"):
        short.path_trajectory()


def test_demo_adds_the_fastest_trajectory_from_its_x0(tmp_path, capsys):
    from importlib import resources

    from kinoreach.io.problem_file import load_problem_file

    assert main(["demo", "planar2r", "--out", str(tmp_path), "--json", "--no-figures"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["closed_loop"]["status"] == "reached"  # its current outputs stay
    assert summary["trajectory"]["kind"] == "theorem1"
    with resources.as_file(resources.files("kinoreach") / "data" / "planar2r.toml") as f:
        built = build(load_problem_file(f))
    ras = kr.reach_avoid_set(built.problem, built.target, built.eps, options=built.options,
                             n_scan=built.n_scan)
    fast = ras.fastest(built.x0)
    assert abs(summary["trajectory"]["fastest_duration_s"] - fast.duration) <= 1e-9
    assert fast.duration < summary["closed_loop"]["time_to_target_s"]
    t = times_of(tmp_path / "fastest_joint_trajectory.json")
    assert abs(t[-1] - fast.duration) <= 1e-9 and np.all(np.diff(t) > 0)
    rows = list(csv.reader((tmp_path / "fastest.csv").open()))
    assert float(rows[-1][0]) == pytest.approx(fast.duration, abs=1e-9)
    for name in ("trajectory.csv", "joint_trajectory.json", "joint_trajectory.yaml"):
        assert (tmp_path / name).exists(), name
