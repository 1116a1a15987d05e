"""Start-up cost without changed results: what ``import kinoreach`` and the CLI's
commands load (in fresh interpreters), models built without meshes equal to
example-robot-data's, the libyaml emitter's text, and figures that still show the
reach-avoid set's boundary points exactly (no timing assertions)."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import kinoreach as kr

HEAVY = ("matplotlib", "dask", "distributed", "scipy", "pinocchio", "example_robot_data")


def _loaded_after(code: str, top: bool = True) -> set[str]:
    """Top-level packages (``top``, else all modules) in sys.modules after running
    ``code`` in a fresh interpreter."""
    names = "{m.split('.')[0] for m in sys.modules}" if top else "set(sys.modules)"
    probe = (f"{code}\nimport sys, json\n"
             f"print(json.dumps(sorted({names})))")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                         env=env, check=True, timeout=120)
    return set(json.loads(out.stdout.strip().splitlines()[-1]))


def test_import_kinoreach_loads_no_heavy_dependency():
    loaded = _loaded_after("import kinoreach")
    assert not loaded & set(HEAVY), loaded & set(HEAVY)


def test_cli_help_and_robots_load_no_scipy_or_matplotlib():
    helped = _loaded_after("from kinoreach.app.cli import main\n"
                           "import contextlib, io\n"
                           "with contextlib.redirect_stdout(io.StringIO()): main(['--help'])")
    assert not helped & {"numpy", *HEAVY}
    listed = _loaded_after("from kinoreach.app.cli import main\n"
                           "import contextlib, io\n"
                           "with contextlib.redirect_stdout(io.StringIO()) as f:\n"
                           "    assert main(['robots']) == 0\n"
                           "assert 'ur10' in f.getvalue().split()")
    assert not listed & {"matplotlib", "scipy", "dask", "distributed"}


def test_solve_without_figures_loads_no_matplotlib(tmp_path):
    problem = tmp_path / "p.toml"
    problem.write_text('[robot]\nname = "planar2r"\n[path]\nkind = "line"\nstart = [0.0, 0.0]\n'
                       'end = [1.0, 0.5]\n[target]\ns = 1.0\nsd_min = 0.0\nsd_max = 0.5\n'
                       '[simulate]\nx0 = [0.0, 0.0]\n')
    loaded = _loaded_after("from kinoreach.app.cli import main\n"
                           f"assert main(['solve', {str(problem)!r}, '--out', "
                           f"{str(tmp_path / 'o')!r}, '--quiet', '--no-figures']) == 0",
                           top=False)
    top = {m.split(".")[0] for m in loaded}
    assert not top & {"matplotlib", "dask", "distributed"}, top
    assert "yaml" not in top  # joint_trajectory.yaml of plain words is written directly
    assert "scipy.interpolate" not in loaded  # a line: no spline is made
    assert (tmp_path / "o" / "result.json").exists()
    assert (tmp_path / "o" / "joint_trajectory.yaml").exists()


def test_check_loads_no_integrator_or_matplotlib(tmp_path):
    """``kinoreach check`` validates and builds the problem: SciPy's integrators (the
    flow module, only needed for the set) and matplotlib stay unloaded."""
    problem = tmp_path / "p.toml"
    problem.write_text('[robot]\nname = "planar2r"\n[path]\nkind = "line"\nstart = [0.0, 0.0]\n'
                       'end = [1.0, 0.5]\n[target]\ns = 1.0\nsd_min = 0.0\nsd_max = 0.5\n')
    code = ("from kinoreach.app.cli import main\nimport contextlib, io, sys\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    assert main(['check', {str(problem)!r}]) == 0\n"
            "print('integrate' if 'scipy.integrate' in sys.modules else 'none')")
    env = {**os.environ, "MPLBACKEND": "Agg"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         check=True, timeout=120)
    assert out.stdout.strip().splitlines()[-1] == "none"
    assert "matplotlib" not in _loaded_after(code)


def test_public_names_resolve_lazily_to_the_defining_objects():
    import kinoreach.motion.closed_loop  # binding the submodule must not hide the function
    import kinoreach.reachavoid

    assert kr.simulate is sys.modules["kinoreach.motion.closed_loop"].simulate  # as before: eager
    assert kr.reach_avoid_set is kinoreach.reachavoid.reach_avoid_set
    for name in kr.__all__:
        assert getattr(kr, name) is not None, name
    assert set(kr.__all__) <= set(dir(kr))
    with pytest.raises(AttributeError, match="no_such_name"):
        kr.no_such_name  # noqa: B018


@pytest.mark.parametrize("name", ["ur10", "ur5", "kinova", "double_pendulum"])
def test_model_without_meshes_equals_example_robot_data(name):
    import example_robot_data as erd

    from kinoreach.model.catalog import _erd_model

    model = _erd_model(name)
    assert model.saveToString() == erd.load(name).model.saveToString()
    model.gravity.linear = np.array([1.0, 2.0, 3.0])  # a copy: the cache is untouched
    assert np.allclose(_erd_model(name).gravity.linear, erd.load(name).model.gravity.linear)


def test_yaml_text_is_pyyaml_safe_dump():
    yaml = pytest.importorskip("yaml")
    from kinoreach.motion.joint_trajectory import to_yaml_text as _yaml

    doc = {"joint_names": ["a", "b"], "points": [
        {"positions": [0.1, -1e-17, 3.0, float("inf")], "time_from_start": {"sec": 1,
                                                                             "nanosec": 5}}
        for _ in range(3)], "note": "x: y", "empty": None, "flag": True}
    assert _yaml(doc) == yaml.safe_dump(doc, sort_keys=False)


def test_decimate_keeps_every_pixel_columns_extremes_and_ends():
    from kinoreach.io.plot import decimate

    rng = np.random.default_rng(1)
    x = np.sort(rng.uniform(0.0, 3.0, 20_000))
    y = np.sin(7 * x) + 0.2 * rng.standard_normal(x.size)
    columns = 120
    xd, yd = decimate(x, y, columns)
    assert xd.size < 4 * columns + 1 and np.all(np.diff(xd) > 0)
    assert (xd[0], yd[0], xd[-1], yd[-1]) == (x[0], y[0], x[-1], y[-1])
    col = np.minimum(((x - x[0]) / (x[-1] - x[0]) * columns).astype(int), columns - 1)
    cold = np.minimum(((xd - x[0]) / (x[-1] - x[0]) * columns).astype(int), columns - 1)
    for k in range(columns):
        assert y[col == k].min() == yd[cold == k].min()
        assert y[col == k].max() == yd[cold == k].max()
    short = np.arange(10.0)
    np.testing.assert_array_equal(decimate(short, short ** 2, columns)[1], short ** 2)


def _lines_contain(ax, s: np.ndarray, sd: np.ndarray) -> bool:
    for line in ax.lines:
        xs, ys = np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float)
        if xs.shape == s.shape and np.array_equal(xs, s) and np.array_equal(ys, sd):
            return True
    return False


def test_figures_draw_the_sets_boundary_points(ur5_problem):
    """Phase plane and triptych still draw every vertex of R_eps's upper and lower
    polylines (as result.json stores them), and x_a, x_d; the time histories draw
    every local extreme of s-dot."""
    from kinoreach.io import plot

    target = kr.Target(0.9, 2.0, 4.0)
    ras = kr.reach_avoid_set(ur5_problem, target, 0.01)
    poly = ras.polylines()
    s = np.asarray(poly["s"], float)
    for fig in (plot.phase_plane(ras), plot.triptych(ras)):
        ax = fig.axes[-1]
        assert _lines_contain(ax, s, np.asarray(poly["upper"], float))
        assert _lines_contain(ax, s, np.asarray(poly["lower"], float))
        marks = {(float(ln.get_xdata()[0]), float(ln.get_ydata()[0])) for ln in ax.lines
                 if len(ln.get_xdata()) == 1}
        assert tuple(map(float, ras.x_a)) in marks and tuple(map(float, ras.x_d)) in marks
    traj = ras.fastest([0.0, 0.0]) if ras.contains([0.0], [0.0])[0] else \
        ras.fastest([0.1, 2.0])
    fig = plot.time_histories(traj)
    smp = traj.sample(traj.duration / plot.HISTORY_SAMPLES)
    drawn = fig.axes[1].lines[0]
    ys = np.asarray(drawn.get_ydata(), float)
    assert ys.max() == smp["sd"].max() and ys.min() == smp["sd"].min()
    assert np.isin(ys, smp["sd"]).all()  # only true samples, none invented
