"""kinoreach.app.batch: many problems on a Dask cluster, resumable, equal to single runs.

The engine tests share one 2-worker LocalCluster. Every job result is compared with
an independent single run (parse, build a fresh problem, ``reach_avoid_set``) to
1e-12, so a cache that leaked state between jobs, a lost or duplicated job, or a
result written for the wrong job would fail.
"""

from __future__ import annotations

import copy
import json
import logging
import os
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

import kinoreach as kr
from kinoreach import batch
from kinoreach.app.batch import engine as batch_engine
from kinoreach.app.batch import solve as batch_solve
from kinoreach.app.batch import worker as batch_worker
from kinoreach.io.problem_file import build, parse_problem

distributed = pytest.importorskip("distributed")
psutil = pytest.importorskip("psutil")

DEMO = Path(kr.__file__).parent / "data" / "planar2r.toml"
TABLE = tomllib.loads(DEMO.read_text())
#: C_u(0.9) = 4.148 for the demo arm: 5 and 50 put the target outside X (infeasible);
#: -1 (negative) and 0.2 (below target.sd_min = 0.5) are refused by the file schema
SD_MAX = [-1.0, 0.2, 0.8, 1.2, 1.5, 2.0, 3.0, 4.0, 5.0, 50.0]
EPS = [1e-2, 3e-3, 1e-3, 1e-4]
TOL = 1e-12
#: a valid job that runs for many seconds (the problem-file bounds refuse an absurd
#: n_scan): a 31-waypoint UR10 planner spline with chord knots and stubs (the stress
#: corpus's path 1, benchmarks/stress_planner_paths.py) under a torque-speed curve (no
#: closed form of X: RNEA at every point of every integration), at eps = 1e-6 on the
#: finest scan grid allowed: over 60 s, far past the 2 s timeout and the 0.5 s kill of
#: the tests that use it. (With constant torque limits it took 53 s while the dynamics
#: cache of this path did not converge, and takes ~2 s since the cache halves only the
#: panels above its tolerance: src/kinoreach/dynamics.py.)
_WP = np.loadtxt(Path(__file__).resolve().parent / "data" / "ur10_chord_stubs_31_waypoints.csv",
                 delimiter=",", skiprows=1).tolist()
SLOW_TABLE = {"robot": {"name": "ur10",
                        "torque_speed": {"stall": [330.0, 330.0, 150.0, 54.0, 54.0, 54.0],
                                         "no_load_speed": [4.0, 4.0, 6.0, 6.0, 6.0, 6.0]}},
              "path": {"kind": "spline", "waypoints": _WP, "knots": "chord"},
              "limits": {"joint_velocity": "none"},
              "target": {"s": 1.0, "sd_min": 0.0, "sd_max": 0.013252279136641835},
              "solver": {"eps": 1e-6, "n_scan": 100000}}


def single_run(table):
    """The job computed alone, the way a user would: a fresh problem every time."""
    try:
        b = build(parse_problem(copy.deepcopy(table), "<direct>"))
        ras = kr.reach_avoid_set(b.problem, b.target, b.eps, options=b.options,
                                 n_scan=b.n_scan)
    except kr.InfeasibleError:
        return "infeasible", None
    except kr.InvalidInputError:
        return "bad_input", None
    return "ok", ras


def assert_same_set(res: batch.JobResult, ras) -> None:
    poly = ras.polylines()
    assert res.s.shape == poly["s"].shape
    for key, got in (("s", res.s), ("upper", res.upper), ("lower", res.lower)):
        np.testing.assert_allclose(got, poly[key], rtol=0, atol=TOL, err_msg=key)
    c = ras.target.s
    for name, s in (("start", ras.s_min), ("target", c)):
        w = res.windows[name]
        assert w["s"] == pytest.approx(s, abs=TOL)
        assert w["sd_min"] == pytest.approx(float(ras.lower([s])[0]), abs=TOL)
        assert w["sd_max"] == pytest.approx(float(ras.upper([s])[0]), abs=TOL)
    sm = res.summary
    assert sm["situation"] == ras.situation
    assert sm["s_min"] == pytest.approx(ras.s_min, abs=TOL)
    np.testing.assert_allclose(sm["x_a"], ras.x_a, rtol=0, atol=TOL)
    np.testing.assert_allclose(sm["x_d"], ras.x_d, rtol=0, atol=TOL)
    for side, ivs in ras.intervals.items():
        got = sm["intervals"][side]
        assert [g["kind"] for g in got] == [iv.kind for iv in ivs]
        np.testing.assert_allclose([[g["s_lo"], g["s_hi"]] for g in got],
                                   np.array([[iv.s_lo, iv.s_hi] for iv in ivs]).reshape(-1, 2),
                                   rtol=0, atol=TOL)


def sweep_tables(sd_max, eps):
    out = []
    for sd in sd_max:
        for e in eps:
            t = copy.deepcopy(TABLE)
            t["target"]["sd_max"] = sd
            t["solver"]["eps"] = e
            out.append(t)
    return out


# ----------------------------------------------------------------- no engine
def test_parse_vary_reads_toml_values():
    v = batch.parse_vary(["target.sd_max=1,2.5,1e-3", "robot.lengths=[1.0, 0.8],[1, 1]",
                          "robot.name=ur5,\"planar2r\"", "robot.gravity=true,false"])
    assert v["target.sd_max"] == [1, 2.5, 1e-3] and isinstance(v["target.sd_max"][0], int)
    assert v["robot.lengths"] == [[1.0, 0.8], [1, 1]]
    assert v["robot.name"] == ["ur5", "planar2r"]
    assert v["robot.gravity"] == [True, False]
    for bad in (["target.sd_max"], ["target..x=1"], ["target.sd_max=1,,2"], ["=1"],
                ["a=1", "a=2"]):
        with pytest.raises(kr.InvalidInputError) as exc:
            batch.parse_vary(bad)
        assert exc.value.field == "vary"


def test_sweep_is_the_cartesian_product_with_stable_ids(tmp_path):
    jobs = batch.expand_jobs(DEMO, {"target.sd_max": [1.0, 2.0, 3.0], "solver.eps": [1e-2, 1e-3]})
    assert len(jobs) == 6
    got = [(j.table["target"]["sd_max"], j.table["solver"]["eps"]) for j in jobs]
    assert got == [(1.0, 1e-2), (1.0, 1e-3), (2.0, 1e-2), (2.0, 1e-3), (3.0, 1e-2), (3.0, 1e-3)]
    assert all(j.table["path"] == TABLE["path"] for j in jobs)  # the rest is untouched
    # the id is a function of the table only: same table (any key order) -> same id
    again = batch.expand_jobs([DEMO], {"target.sd_max": [1.0, 2.0, 3.0],
                                       "solver.eps": [1e-2, 1e-3]})
    assert [j.id for j in again] == [j.id for j in jobs]
    shuffled = dict(reversed(list(jobs[0].table.items())))
    assert batch.job_id(shuffled) == jobs[0].id
    assert len({j.id for j in jobs}) == 6
    # a JSONL of the same tables gives the same jobs; a bad line is a bad job
    lines = [json.dumps(j.table) for j in jobs[:3]] + ["", "not json", "[1, 2]"]
    (tmp_path / "jobs.jsonl").write_text("\n".join(lines) + "\n")
    from_jsonl = batch.expand_jobs(tmp_path / "jobs.jsonl")
    assert [j.id for j in from_jsonl[:3]] == [j.id for j in jobs[:3]]
    assert [j.source.rsplit(":", 1)[1] for j in from_jsonl] == ["1", "2", "3", "5", "6"]
    assert [j.table is None for j in from_jsonl] == [False] * 3 + [True] * 2
    assert from_jsonl[3].error["field"] == "file"
    # a folder: its .toml and .jsonl files; duplicates are one job
    (tmp_path / "a.toml").write_text(DEMO.read_text())
    (tmp_path / "broken.toml").write_text("[robot\nname =")
    folder = batch.expand_jobs(tmp_path)
    assert len(folder) == 1 + 1 + 5
    broken = next(j for j in folder if j.source.endswith("broken.toml"))
    assert broken.table is None and "invalid TOML" in broken.error["message"]
    assert batch.expand_jobs([DEMO, DEMO]) == batch.expand_jobs(DEMO)
    with pytest.raises(kr.InvalidInputError, match="no such file"):
        batch.expand_jobs(tmp_path / "missing.toml")
    with pytest.raises(kr.InvalidInputError, match="not a table"):
        batch.expand_jobs(DEMO, {"robot.name.x": [1]})


def test_job_settings_are_those_build_makes():
    """The worker reuses a cached problem and takes the per-job settings from the
    validated table: they must be what build() would have made."""
    for t in sweep_tables([0.8, 3.0], [1e-2, 1e-4]) + [TABLE]:
        t = copy.deepcopy(t)
        t.setdefault("solver", {})["n_scan"] = 500
        spec = parse_problem(t, "<t>")
        b = build(spec)
        target, eps, options, n_scan = batch_solve._settings(spec.echo())
        assert target == b.target and eps == b.eps and options == b.options
        assert n_scan == b.n_scan


def test_solve_table_reuses_the_problem_and_matches_a_fresh_run():
    cache = batch.ModelCache(size=1)
    tables = sweep_tables([1.2, 3.0], [1e-2, 1e-3])
    records = [batch.solve_table(t, cache=cache) for t in tables]
    assert [r["cached"] for r in records] == [False, True, True, True]
    assert cache.hits == 3 and cache.misses == 1
    for t, rec in zip(tables, records):
        status, ras = single_run(t)
        assert rec["status"] == status == "ok"
        doc = {"id": "x", "status": rec["status"], "result": rec["result"]}
        assert_same_set(batch.JobResult.from_document(json.loads(json.dumps(doc))), ras)
    other = copy.deepcopy(TABLE)
    other["robot"]["masses"] = [1.0, 1.5]
    assert batch.solve_table(other, cache=cache)["cached"] is False
    assert batch.solve_table(tables[0], cache=cache)["cached"] is False  # size 1: evicted
    bad = batch.solve_table({"robot": {"name": "planar2r"}}, cache=cache)
    assert bad["status"] == "bad_input" and bad["error"]["field"] == "path"


def test_unreadable_jobs_need_no_engine(tmp_path):
    (tmp_path / "bad.jsonl").write_text("{oops\n\"a string\"\n")
    rep = batch.run(tmp_path / "bad.jsonl", tmp_path / "out", client=None)
    assert rep.counts["bad_input"] == 2 and rep.workers is None  # no cluster was started
    assert rep.computed == 2 and rep.skipped == 0
    again = batch.run(tmp_path / "bad.jsonl", tmp_path / "out", client=None)
    assert again.computed == 0 and again.skipped == 2
    loaded = batch.load(tmp_path / "out")
    assert [r.status for r in loaded.values()] == ["bad_input", "bad_input"]
    assert all(r.error["field"] == "file" for r in loaded.values())


def test_bad_arguments(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    with pytest.raises(kr.InvalidInputError) as exc:
        batch.run(DEMO, tmp_path / "file")
    assert exc.value.field == "out"
    for kw, name in (({"timeout": 0}, "timeout"), ({"timeout": float("nan")}, "timeout"),
                     ({"workers": 0}, "workers"),
                     ({"workers": 2, "scheduler": "tcp://x:1"}, "workers"),
                     ({"redo": ["ok", "retry"]}, "redo")):
        with pytest.raises(kr.InvalidInputError) as exc:
            batch.run(DEMO, tmp_path / "o", **kw)
        assert exc.value.field == name
    with pytest.raises(kr.InvalidInputError):
        batch.load(tmp_path / "nothing-here")
    assert batch.batch_main([str(DEMO), "--out", str(tmp_path / "o"), "--vary", "x"]) == 2
    assert batch.batch_main([str(tmp_path / "missing.toml"), "--out", str(tmp_path / "o")]) == 2
    assert batch.batch_main([str(DEMO)]) == 2  # --out is required
    err = capsys.readouterr().err
    assert "vary: 'x'" in err and "no such file" in err


def test_an_unreachable_scheduler_is_an_engine_error(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(batch_engine, "CONNECT_TIMEOUT", 0.5)
    argv = [str(DEMO), "--out", str(tmp_path), "--scheduler", "tcp://127.0.0.1:1", "--quiet"]
    assert batch.batch_main(argv) == 1
    assert "scheduler: cannot connect to 'tcp://127.0.0.1:1'" in capsys.readouterr().err
    assert json.loads((tmp_path / "manifest.json").read_text())["counts"]["pending"] == 1


def test_progress_line_only_on_a_terminal():
    import io

    class Terminal(io.StringIO):
        def isatty(self):
            return True

    for stream, shown in ((Terminal(), True), (io.StringIO(), False)):
        bar = batch_engine._Progress(True, 40, stream)
        bar.update(3, {"ok": 2, "bad_input": 1})
        bar.done()
        text = stream.getvalue()
        assert ("3/40  ok 2 infeasible 0 bad_input 1 failed 0 timeout 0" in text) == shown
        assert text.endswith("\r\033[K") == shown
    quiet = Terminal()
    batch_engine._Progress(False, 40, quiet).update(1, {})
    assert quiet.getvalue() == ""


def test_import_kinoreach_does_not_load_dask():
    code = "import sys, kinoreach; kinoreach.batch.run; print(sorted(m for m in sys.modules " \
           "if m.split('.')[0] in ('dask', 'distributed')))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"


def test_a_crashed_job_process_is_a_failed_job_and_is_replaced():
    """What a segfault in a job would do: the job fails, the next one gets a new process."""
    import threading

    runner = batch_worker._Runner()
    runner.start()
    quick = {"table": TABLE, "source": "<quick>", "base_dir": None}
    first = json.loads(runner.run(quick, timeout=120))
    assert first["status"] == "ok"
    slow = {"table": copy.deepcopy(SLOW_TABLE), "source": "<slow>", "base_dir": None}
    pid = runner.pid
    killer = threading.Timer(0.5, os.kill, (pid, signal.SIGKILL))
    killer.start()
    try:
        crashed = runner.run(slow, timeout=120)
        assert crashed["status"] == "failed" and crashed["error"]["type"] == "RunnerCrashed"
        assert "exit code -9" in crashed["error"]["message"]
        again = json.loads(runner.run(quick, timeout=120))
        assert again["status"] == "ok" and runner.pid != pid
        assert again["result"]["boundaries"] == first["result"]["boundaries"]
    finally:
        killer.cancel()
        runner.stop()


# ---------------------------------------------------------------- the engine
@pytest.fixture(scope="module")
def client():
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", silence_logs=logging.ERROR) as cluster, \
            distributed.Client(cluster) as c:
        yield c


@pytest.fixture(scope="module")
def sweep(client, tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep")
    seen = []
    report = batch.run(DEMO, out, client=client, timeout=120,
                       vary={"target.sd_max": SD_MAX, "solver.eps": EPS},
                       on_result=seen.append)
    return out, report, seen


def test_sweep_on_two_workers_equals_single_runs(sweep):
    out, report, seen = sweep
    assert len(report.results) == 40 and report.computed == 40 and report.skipped == 0
    assert len(seen) == 40 and len({r.id for r in seen}) == 40
    assert report.counts == {"ok": 24, "infeasible": 8, "bad_input": 8, "failed": 0,
                             "timeout": 0}
    loaded = batch.load(out)
    assert list(loaded) == list(report.results)  # the manifest keeps the job order
    jobs = batch.expand_jobs(DEMO, {"target.sd_max": SD_MAX, "solver.eps": EPS})
    assert [j.id for j in jobs] == list(loaded)
    for job in jobs:
        res = loaded[job.id]
        assert res.table == job.table
        status, ras = single_run(job.table)
        assert res.status == status, (job.table["target"], res.error)
        if ras is not None:
            assert_same_set(res, ras)
        else:
            assert res.summary is None and res.error["message"]
    bad = next(r for r in loaded.values() if r.table["target"]["sd_max"] == -1.0)
    assert bad.error["field"] == "target.sd_max" and "-1" in bad.error["message"]
    infeasible = next(r for r in loaded.values() if r.status == "infeasible")
    assert infeasible.error["type"] == "InfeasibleError"
    # both workers ran jobs, and reused their built problem
    assert len({r.worker["address"] for r in seen if r.worker}) == 2
    docs = [json.loads(f.read_text()) for f in (out / "jobs").glob("*.json")]
    assert sum(d["cached_problem"] for d in docs) >= 20
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["counts"]["ok"] == 24 and manifest["counts"]["pending"] == 0


def test_rerun_skips_finished_jobs(sweep, client):
    out, report, _ = sweep
    files = sorted((out / "jobs").glob("*.json"))
    stamp = {f.name: f.stat().st_mtime_ns for f in files}
    seen = []
    again = batch.run(DEMO, out, client=client, vary={"target.sd_max": SD_MAX,
                                                      "solver.eps": EPS}, on_result=seen.append)
    assert again.computed == 0 and again.skipped == 40 and seen == []
    assert {f.name: f.stat().st_mtime_ns for f in files} == stamp  # nothing rewritten
    assert again.counts == report.counts
    lost = next(r for r in report.results.values() if r.ok)
    (out / "jobs" / f"{lost.id}.json").unlink()
    third = batch.run(DEMO, out, client=client, vary={"target.sd_max": SD_MAX,
                                                      "solver.eps": EPS}, on_result=seen.append)
    assert third.computed == 1 and [r.id for r in seen] == [lost.id]
    np.testing.assert_array_equal(seen[0].upper, lost.upper)
    # a job recorded as failed (e.g. its worker's environment was broken) is tried again
    victim = next(r for r in report.results.values() if r.status == "infeasible")
    path = out / "jobs" / f"{victim.id}.json"
    doc = json.loads(path.read_text())
    path.write_text(json.dumps({**doc, "status": "failed"}))
    fourth = batch.run(DEMO, out, client=client, vary={"target.sd_max": SD_MAX,
                                                       "solver.eps": EPS})
    assert fourth.computed == 1 and fourth.counts == report.counts
    assert json.loads(path.read_text())["status"] == "infeasible"


def test_timeout_stops_the_job_not_the_batch(client, tmp_path):
    slow = copy.deepcopy(SLOW_TABLE)
    quick = sweep_tables([1.0, 2.0, 3.0], [1e-2])
    t0 = time.perf_counter()
    rep = batch.run([slow, *quick], tmp_path, client=client, timeout=2.0)
    wall = time.perf_counter() - t0
    by_status = {r.source: r.status for r in rep.results.values()}
    assert by_status == {"<table 0>": "timeout", "<table 1>": "ok", "<table 2>": "ok",
                         "<table 3>": "ok"}
    timed_out = next(r for r in rep.results.values() if r.status == "timeout")
    assert timed_out.error["field"] == "timeout" and "2 s" in timed_out.error["message"]
    assert 2.0 <= timed_out.time < 10.0 and wall < 60.0
    # the job's process was stopped, not left running
    pid = timed_out.worker["runner_pid"]
    assert pid is not None and not (psutil.pid_exists(pid) and psutil.Process(pid).status()
                                    != psutil.STATUS_ZOMBIE)
    # the worker goes on: its job process was replaced and solves the next job
    after = batch.run(quick, tmp_path / "after", client=client, timeout=30.0)
    assert after.counts["ok"] == 3


def test_a_killed_worker_loses_no_job(client, tmp_path):
    client.wait_for_workers(2)
    tables = sweep_tables([0.9, 1.3, 2.5], [1e-2, 2e-3, 5e-4, 2e-4])
    killed: dict[str, object] = {}

    def kill_a_busy_worker(result):
        if killed or len(seen) < 2:
            return
        busy = {a: keys for a, keys in client.processing().items() if keys}
        if not busy:  # between two jobs: try at the next result
            return
        addr = min(busy)
        pid = client.run(os.getpid, workers=[addr])[addr]
        killed.update(pid=pid, addr=addr, keys=list(busy[addr]),
                      children=[c.pid for c in psutil.Process(pid).children()])
        os.kill(pid, signal.SIGKILL)

    seen: list[batch.JobResult] = []
    rep = batch.run(tables, tmp_path, client=client, timeout=120,
                    on_result=lambda r: (seen.append(r), kill_a_busy_worker(r)))
    assert killed and killed["keys"], "no worker was busy when one was killed"
    assert len(rep.results) == 12 and rep.counts["ok"] == 12, rep.counts
    assert len(seen) == 12 and len({r.id for r in seen}) == 12
    assert killed["pid"] not in client.run(os.getpid).values()
    # the job that was running on the killed worker was run again, elsewhere
    lost_ids = {k.split("-")[1] for k in killed["keys"]}
    assert all(rep.results[i].worker["pid"] != killed["pid"] for i in lost_ids)
    loaded = batch.load(tmp_path)
    for t in tables:
        status, ras = single_run(t)
        assert status == "ok"
        assert_same_set(loaded[batch.job_id(t)], ras)
    # the killed worker's job process did not outlive it
    deadline = time.time() + 10
    while time.time() < deadline and any(psutil.pid_exists(p) and psutil.Process(p).status()
                                         != psutil.STATUS_ZOMBIE for p in killed["children"]):
        time.sleep(0.2)
    assert not any(psutil.pid_exists(p) and psutil.Process(p).status() != psutil.STATUS_ZOMBIE
                   for p in killed["children"])
    client.wait_for_workers(2, timeout=60)


def test_cli_on_a_running_scheduler(client, tmp_path, capsys):
    out = tmp_path / "cli"
    argv = [str(DEMO), "--out", str(out), "--scheduler", client.scheduler.address,
            "--vary", "target.sd_max=1.0,1.5,9", "--vary", "solver.eps=1e-2,1e-3",
            "--timeout", "60", "--json"]
    assert batch.batch_main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["counts"] == {"ok": 4, "infeasible": 2, "bad_input": 0, "failed": 0,
                                 "timeout": 0}
    assert summary["computed"] == 6 and len(summary["problems"]) == 2
    assert len(list((out / "jobs").glob("*.json"))) == 6
    # the cluster it visited keeps no job processes of ours
    assert not any(batch.PLUGIN_NAME in p for p in client.run(
        lambda dask_worker: list(dask_worker.plugins)).values())
    assert batch.batch_main(argv[:-1] + ["--quiet"]) == 0
    assert capsys.readouterr().out == ""
    assert batch.batch_main(argv[:-1]) == 0
    table = capsys.readouterr().out
    assert "(0 computed, 6 already done)" in table
    assert [ln.split()[:2] for ln in table.splitlines()[2:5]] == [["ok", "4"],
                                                                   ["infeasible", "2"],
                                                                   ["bad_input", "0"]]


def test_embedded_cluster_by_default(tmp_path, capsys):
    argv = [str(DEMO), "--out", str(tmp_path), "--workers", "1", "--vary",
            "target.sd_max=1.0,2.0", "--json"]
    assert batch.batch_main(argv) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["workers"] == 1 and summary["counts"]["ok"] == 2
    for r in batch.load(tmp_path).values():
        status, ras = single_run(r.table)
        assert status == r.status == "ok"
        assert_same_set(r, ras)
