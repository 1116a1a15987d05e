"""Many problems at once on a Dask distributed cluster, with resumable results.

:func:`run` takes problem files, folders of them, JSONL files of problem tables (one
TOML-equivalent table per line) or tables given in Python, optionally multiplied by
a sweep (``vary={"target.sd_max": [1, 2, 3]}``: the cartesian product over every
varied field), and solves every job on a Dask cluster: an embedded
:class:`distributed.LocalCluster` (one single-threaded worker per core, in the
calling process, each with its job process) by default, or an existing cluster
(``client=`` or ``scheduler="tcp://host:8786"``).

Each job's result is one compact JSON file ``OUT/jobs/<job-id>.json`` (the job-id is
a hash of the job's table, so it is stable across runs), written atomically by the
client as soon as the job finishes, and ``OUT/manifest.json`` indexes them. A rerun
into the same folder skips every job that already has a result (except ``failed``
and ``timeout`` ones, which are tried again), so an interrupted batch resumes where
it stopped. :func:`load` reads a folder back as :class:`JobResult` objects.

Where a job runs
----------------
Every worker runs its jobs in a child process (one per worker thread) that it keeps
for the whole batch. The child holds the worker's cache of built problems and is
killed when a job passes its timeout (Python cannot stop a thread; killing the child
stops the job for certain and frees the worker for the next one). A child that
crashes or is killed is replaced for the next job; a worker that dies is replaced by
Dask, which reruns the jobs it held, so no job is lost.

The cache
---------
:func:`kinoreach.io.problem_file.build` builds a problem's robot, path and limits
together, so the unit a worker can reuse is the built :class:`~kinoreach.Problem`:
the cache maps the job's ``robot``, ``path`` and ``limits`` tables (as validated) to
the problem built from them. A sweep over the target or the solver settings then
loads each robot once per worker (a UR5 takes about 0.5 s to load, its reach-avoid
set about 0.03 s) and also reuses the problem's dynamics cache and boundary tables.
A Problem's cached state is a deterministic function of the problem, so a reused
problem gives the same set as a fresh one (the tests compare them to 1e-12). The
cache is the only state kept between jobs; it lives in the worker's child process
(a local of :func:`~kinoreach.app.batch.worker._serve`), never in a module, and is bounded
(:data:`~kinoreach.app.batch.solve.MODEL_CACHE_SIZE` problems, least recently used dropped first).

The modules: :mod:`.jobs` (what the jobs are), :mod:`.solve` (one job, any process),
:mod:`.worker` (the child processes on the workers), :mod:`.store` (the results
folder), :mod:`.engine` (the cluster and :func:`run`) and :mod:`.cli`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from .cli import batch_main
from .engine import DEFAULT_TIMEOUT, REDO_DEFAULT, release, run
from .jobs import Job, expand_jobs, job_id, parse_vary
from .store import JOBS_DIR, MANIFEST, STATUSES, BatchReport, JobResult, load
from .worker import PLUGIN_NAME

if TYPE_CHECKING:  # the same names, eagerly, for type checkers
    from .solve import MODEL_CACHE_SIZE, ModelCache, set_document, solve_table

#: names of :mod:`.solve`, imported on first use (PEP 562): it loads the whole problem
#: stack (Pinocchio, SciPy), which a batch's client does not need, its job processes do
_SOLVE_NAMES = ("MODEL_CACHE_SIZE", "ModelCache", "set_document", "solve_table")


def __getattr__(name: str) -> Any:
    if name in _SOLVE_NAMES:
        value = getattr(importlib.import_module(".solve", __name__), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = ["DEFAULT_TIMEOUT", "JOBS_DIR", "MANIFEST", "MODEL_CACHE_SIZE", "PLUGIN_NAME",
           "REDO_DEFAULT", "STATUSES",
           "BatchReport", "Job", "JobResult", "ModelCache", "batch_main",
           "expand_jobs", "job_id", "load", "parse_vary", "release", "run", "set_document",
           "solve_table"]
