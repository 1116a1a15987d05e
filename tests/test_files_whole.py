"""Files that must stay whole (issue #25): one batch at a time in a results folder, a
full disk and an empty --out as one clean error in every command, Ctrl-C exiting 130
with the outputs either the earlier run's or this run's, and the problem-file checks
that refuse before any job starts.

case -> property (why):
- empty --out            -> exit 2 "out: empty path" for demo, solve, batch (it named the
                            current folder for one command and the default for another)
- full disk              -> exit 2, one line naming out, the file, "No space left on
                            device" (batch printed a traceback)
- two batches, one --out -> the second refuses, naming pid, host and start time (their
                            manifests overwrote each other's jobs)
- stale batch lock       -> taken over (a killed batch must not block the folder)
- Ctrl-C in solve        -> 130, the folder the previous or the new complete set (a late
                            interrupt left result.json without its figures)
- Ctrl-C in batch        -> 130, the manifest says which jobs are done, a rerun resumes
- misspelt --vary field  -> exit 2 before any job, naming the nearest field (every job
                            was bad_input, exit 0)
- negative URDF mass     -> exit 2 naming robot.model (was a message about simulate.rate)
"""

from __future__ import annotations

import errno
import json
import os
import pty
import select
import signal
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import pytest

import kinoreach as kr
from helpers import PLANAR2R_PROBLEM
from kinoreach import batch
from kinoreach._util import files
from kinoreach.app.batch.lock import LOCK_FILE, FolderLock
from kinoreach.app.cli import main
from kinoreach.io import outputs

DATA = Path(kr.__file__).parent / "data"
ENV = {**os.environ, "MPLBACKEND": "Agg",
       "PYTHONPATH": os.pathsep.join([str(Path(kr.__file__).parents[1]),
                                      os.environ.get("PYTHONPATH", "")])}


def one_line(err: str) -> str:
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


@pytest.fixture
def problem(tmp_path):
    f = tmp_path / "p.toml"
    f.write_text(PLANAR2R_PROBLEM)
    return f


def unreadable_jobs(folder: Path) -> Path:
    """A JSONL job file whose one line is not JSON: a bad_input job, stored without
    starting any engine (the batch's own files are written all the same)."""
    f = folder / "jobs.jsonl"
    f.write_text("{not json\n")
    return f


# ------------------------------------------------------------------ empty --out
def test_an_empty_out_is_refused_by_every_command(problem, tmp_path, monkeypatch, capsys):
    work = tmp_path / "cwd"
    work.mkdir()
    monkeypatch.chdir(work)
    for argv in (["demo", "planar2r", "--out", ""], ["solve", str(problem), "--out", ""],
                 ["solve", str(problem), "--out", "  "],
                 ["batch", str(problem), "--out", ""]):
        assert main(argv) == 2, argv
        line = one_line(capsys.readouterr().err)
        assert "out: empty path" in line, line
    assert list(work.iterdir()) == []  # nothing written into the current folder
    assert not (tmp_path / "p").exists()  # nor to solve's default
    for argv in (["demo", "--help"], ["solve", "--help"], ["batch", "--help"]):
        assert main(argv) == 0
        assert "an empty path is refused" in " ".join(capsys.readouterr().out.split())


# ------------------------------------------------------------------- full disk
@pytest.mark.parametrize("error", [OSError(errno.ENOSPC),
                                   OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))])
def test_a_full_disk_is_one_clean_error_everywhere(error, problem, tmp_path, monkeypatch,
                                                    capsys):
    def full(path, data):
        raise error

    monkeypatch.setattr(files, "write_temp", full)  # atomic_write's first half
    monkeypatch.setattr(outputs, "write_temp", full)  # a run's staged outputs
    runs = {"solve": ["solve", str(problem), "--no-figures"],
            "demo": ["demo", "planar2r", "--no-figures"],
            "batch": ["batch", str(unreadable_jobs(tmp_path))]}
    for name, argv in runs.items():
        out = tmp_path / f"out-{name}"
        assert main([*argv, "--out", str(out)]) == 2, name
        line = one_line(capsys.readouterr().err)
        assert line.startswith("kinoreach: error: out: cannot write "), line
        assert str(out) in line and line.endswith("No space left on device"), line
    assert main([*runs["solve"], "--out", str(tmp_path / "j"), "--json"]) == 2
    doc = json.loads(capsys.readouterr().out)
    assert doc["field"] == "out" and "No space left on device" in doc["message"]


def test_a_full_disk_under_a_job_file_is_the_same_error(tmp_path, monkeypatch, capsys):
    """The manifest is written, then a job's result file meets the full disk."""
    write_temp = files.write_temp

    def full_for_jobs(path, data):
        if Path(path).parent.name == "jobs":
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return write_temp(path, data)

    monkeypatch.setattr(files, "write_temp", full_for_jobs)
    out = tmp_path / "o"
    assert batch.batch_main([str(unreadable_jobs(tmp_path)), "--out", str(out)]) == 2
    line = one_line(capsys.readouterr().err)
    assert str(out / "jobs") in line and line.endswith("No space left on device"), line
    assert not list((out / "jobs").iterdir())  # no half-written file left


# ------------------------------------------------------------- the batch lock
def test_a_held_folder_is_refused_naming_its_holder(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    with FolderLock(out) as held:
        assert batch.batch_main([str(unreadable_jobs(tmp_path)), "--out", str(out)]) == 2
        line = one_line(capsys.readouterr().err)
        assert "is in use by another kinoreach batch" in line
        assert (f"pid {os.getpid()} on host {socket.gethostname()}, started "
                f"{held.info['started']}") in line
        assert not (out / "manifest.json").exists()  # refused before writing anything
    assert (out / LOCK_FILE).read_text() == ""  # released
    assert batch.batch_main([str(unreadable_jobs(tmp_path)), "--out", str(out),
                             "--quiet"]) == 0


def test_a_stale_lock_of_a_dead_batch_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    out = tmp_path / "o"
    out.mkdir()
    (out / LOCK_FILE).write_text(json.dumps({"pid": dead.pid, "host": socket.gethostname(),
                                             "started": "2000-01-01T00:00:00Z"}))
    report = batch.run(unreadable_jobs(tmp_path), out)
    assert report.counts["bad_input"] == 1
    assert (out / LOCK_FILE).read_text() == ""


def _batch_process(*args: str, **kw) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "kinoreach", "batch", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV, **kw)


def _wait_for(check, timeout: float, proc: subprocess.Popen | None = None) -> None:
    deadline = time.monotonic() + timeout
    while not check():
        if proc is not None and proc.poll() is not None:
            raise AssertionError(f"the process ended first: {proc.communicate()}")
        if time.monotonic() > deadline:
            raise AssertionError("timed out")
        time.sleep(0.1)


def test_two_concurrent_batches_into_one_folder_lose_nothing(tmp_path):
    out = tmp_path / "o"
    sweep = ["--vary", "target.sd_max=0.8,1.2,1.5,2.0,3.0,4.0", "--vary",
             "solver.eps=1e-2,1e-3", "--workers", "1", "--quiet"]
    first = _batch_process(str(DATA / "planar2r.toml"), "--out", str(out), *sweep)
    try:
        lock = out / LOCK_FILE
        _wait_for(lambda: lock.exists() and lock.read_text().strip(), 120, first)
        holder = json.loads(lock.read_text())
        second = _batch_process(str(DATA / "planar2r.toml"), "--out", str(out), *sweep)
        _, err = second.communicate(timeout=120)
        assert second.returncode == 2, err
        line = one_line(err)
        assert (f"pid {first.pid} on host {holder['host']}, started {holder['started']}"
                in line), line
        _, err = first.communicate(timeout=300)
        assert first.returncode == 0, err
    finally:
        first.kill()
    manifest = json.loads((out / "manifest.json").read_text())
    assert len(manifest["jobs"]) == 12 and manifest["counts"]["pending"] == 0
    assert len(list((out / "jobs").glob("*.json"))) == 12
    again = _batch_process(str(DATA / "planar2r.toml"), "--out", str(out), *sweep[:-1],
                           "--json")
    doc_text, err = again.communicate(timeout=300)
    assert again.returncode == 0, err
    doc = json.loads(doc_text)
    assert doc["skipped"] == 12 and doc["computed"] == 0


# ------------------------------------------------------------------- Ctrl-C
def _solve_until(argv: list[str], marker: str | None, timeout: float = 300
                 ) -> tuple[int, str]:
    """Run ``kinoreach ARGV`` with stderr on a terminal (so it shows its status
    line); send SIGINT as soon as ``marker`` appears in that line. Returns the exit
    code and what the command wrote to stderr."""
    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-m", "kinoreach", *argv], stdin=subprocess.DEVNULL,
                            stdout=subprocess.DEVNULL, stderr=slave, env=ENV)
    os.close(slave)
    seen, sent = b"", marker is None
    deadline = time.monotonic() + timeout
    try:
        while time.monotonic() < deadline:
            ready, _, _ = select.select([master], [], [], 0.05)
            if ready:
                try:
                    chunk = os.read(master, 4096)
                except OSError:  # the command closed its terminal: it ended
                    break
                if not chunk:
                    break
                seen += chunk
            if not sent and marker.encode() in seen:
                proc.send_signal(signal.SIGINT)
                sent = True
            if proc.poll() is not None and not ready:
                break
        code = proc.wait(timeout=max(deadline - time.monotonic(), 1))
    finally:
        proc.kill()
        os.close(master)
    assert sent, seen
    return code, seen.decode(errors="replace")


def _files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="module")
def ur5_runs(tmp_path_factory):
    """A UR5 problem (a few seconds to solve) and the complete outputs of a first run
    of a variant of it in the folder every interrupted run then writes into."""
    folder = tmp_path_factory.mktemp("ur5")
    text = (DATA / "ur5.toml").read_text()
    variant = folder / "first.toml"
    variant.write_text(text.replace("sd_max = 4.0", "sd_max = 3.0"))
    new = folder / "p.toml"
    new.write_text(text)
    assert tomllib.loads(new.read_text())["target"]["sd_max"] == 4.0
    out = folder / "out"
    assert main(["solve", str(variant), "--out", str(out), "--quiet"]) == 0
    return new, out, _files(out)


@pytest.mark.parametrize("marker", ["building the problem", "computing the reach-avoid set",
                                    "simulating the closed loop", "writing outputs"])
def test_ctrl_c_in_solve_exits_130_and_leaves_one_whole_set(marker, ur5_runs, tmp_path):
    new, first_out, before = ur5_runs
    out = tmp_path / "out"
    out.mkdir()
    for name, data in before.items():  # each case starts from the first run's files
        (out / name).write_bytes(data)
    code, err = _solve_until(["solve", str(new), "--out", str(out)], marker)
    after = _files(out)
    assert set(after) == set(before)  # no temporary file left, nothing missing
    if code == 130:
        assert "kinoreach: interrupted" in err
    else:  # the signal came after the last file: the run finished
        assert code == 0 and marker == "writing outputs", (code, err)
    old_result = after["result.json"] == before["result.json"]
    if old_result:  # the earlier set, untouched
        assert after == before
    else:  # this run's set, every file new
        assert code in (0, 130)
        doc = json.loads(after["result.json"])
        assert doc["inputs"]["target"]["sd_max"] == 4.0
        assert all(after[n] != before[n] for n in after if not n.startswith(".")), \
            [n for n in after if after[n] == before[n]]
    if marker != "writing outputs":
        assert code == 130 and old_result


#: jobs of the Ctrl-C test: enough that the interrupt lands before the last is done (with
#: the compiled engine a job of the paper's problem takes a fraction of a second)
N_JOBS = 100


def test_ctrl_c_in_batch_exits_130_and_a_rerun_resumes(tmp_path):
    out = tmp_path / "o"
    jobs = tmp_path / "jobs.jsonl"
    table = tomllib.loads((DATA / "ur5.toml").read_text())
    lines = []
    for k in range(N_JOBS):  # different targets: different jobs, ~0.1-1 s each
        t = json.loads(json.dumps(table))
        t["target"]["sd_max"] = 3.0 + 1.0 * k / N_JOBS
        t["solver"]["eps"] = 1e-4
        lines.append(json.dumps(t))
    jobs.write_text("\n".join(lines) + "\n")
    proc = _batch_process(str(jobs), "--out", str(out), "--workers", "1", "--quiet",
                          start_new_session=True)  # Ctrl-C: the whole process group
    try:
        _wait_for(lambda: (out / "jobs").is_dir() and any((out / "jobs").glob("*.json")),
                  300, proc)
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130, err
    assert "interrupted (finished jobs are kept; rerun to resume)" in err
    manifest = json.loads((out / "manifest.json").read_text())
    done = {e["id"] for e in manifest["jobs"] if e["status"] != "pending"}
    stored = {p.stem for p in (out / "jobs").glob("*.json")}
    assert len(manifest["jobs"]) == N_JOBS and done == stored and 1 <= len(done) < N_JOBS
    assert all(e["status"] == "ok" for e in manifest["jobs"] if e["id"] in done)
    assert not list((out / "jobs").glob(".*.tmp"))
    assert (out / LOCK_FILE).read_text() == ""
    again = _batch_process(str(jobs), "--out", str(out), "--workers", "1", "--json")
    text, err = again.communicate(timeout=600)
    assert again.returncode == 0, err
    doc = json.loads(text)
    assert doc["skipped"] == len(done) and doc["computed"] == N_JOBS - len(done)
    assert doc["counts"]["ok"] == N_JOBS


# ------------------------------------------------------ refused before any work
def test_a_misspelt_vary_field_is_refused_before_any_job(tmp_path, capsys):
    out = tmp_path / "o"
    argv = [str(DATA / "planar2r.toml"), "--out", str(out), "--vary", "target.sd_mx=1,2"]
    assert batch.batch_main(argv) == 2
    line = one_line(capsys.readouterr().err)
    assert "vary: 'target.sd_mx' is not a field of the problem file" in line
    assert "did you mean 'target.sd_max'?" in line
    assert not out.exists()  # refused before the folder was made
    with pytest.raises(kr.InvalidInputError, match="'solver.eps'") as exc:
        batch.expand_jobs(DATA / "planar2r.toml", {"solver.epsilon": [1e-2]})
    assert exc.value.field == "vary"
    # nested tables and the free keys of robot.lock are fields
    assert len(batch.expand_jobs(DATA / "planar2r.toml",
                                 {"robot.payload.mass": [1.0], "robot.lock.j1": [0.0],
                                  "limits.ee_speed": [{"frame": "tip", "max": 1.0}]})) == 1


NEGATIVE_MASS_URDF = """<robot name="arm">
  <link name="base"/>
  <link name="l1"><inertial><mass value="-1"/><origin xyz="0.5 0 0"/>
   <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/><origin xyz="0.5 0 0"/>
   <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
   <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="20" velocity="2"/></joint>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/>
   <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="10" velocity="2"/></joint>
</robot>"""


def test_solve_refuses_a_negative_urdf_mass_naming_robot_model(tmp_path, capsys):
    (tmp_path / "arm.urdf").write_text(NEGATIVE_MASS_URDF)
    toml = tmp_path / "p.toml"
    toml.write_text('[robot]\nurdf = "arm.urdf"\n[path]\nkind = "line"\nstart = [0.0, 0.0]\n'
                    'end = [1.0, 0.5]\n[target]\ns = 1.0\nsd_min = 0.0\nsd_max = 0.5\n')
    out = tmp_path / "o"
    assert main(["solve", str(toml), "--out", str(out), "--json"]) == 2
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["field"] == "robot.model" and "simulate" not in doc["message"]
    assert "l1" in doc["message"] and "arm.urdf" in doc["message"]
    assert not out.exists()
