"""Batch runs on Dask: many problems at once, one JSON result per job.

    python examples/06_batch_on_dask.py [OUT_DIR]

Two jobs (the paper's UR5 target with two speed windows) on one embedded worker;
results in OUT_DIR/jobs/ (a temporary folder by default). Dask starts its worker
processes by importing this script again, hence the ``__main__`` guard.
"""

import sys
import tempfile
from pathlib import Path

import kinoreach as kr

UR5_START = [1.5707963267948966, 1.5707963267948966, 1.0471975511965976,
             2.0943951023931953, -1.5707963267948966, -1.0471975511965976]
#: a problem table: the TOML problem file's tables, as a dict (see the command line page)
TABLE = {
    "robot": {"name": "ur5"},
    "path": {"kind": "line", "start": UR5_START, "end": [0.0] * 6},
    "limits": {"joint_velocity": "none"},          # the paper's torque-only setting
    "target": {"s": 0.9, "sd_min": 2.0, "sd_max": 4.0},
    "solver": {"eps": 0.01},
}


def main(out: Path) -> None:
    report = kr.batch.run([TABLE], out=out, vary={"target.sd_max": [3.0, 4.0]},
                          workers=1, timeout=120)
    print(report.table())
    for job_id, result in sorted(kr.batch.load(out).items()):
        start = result.windows and result.windows["start"]
        print(job_id, result.status, result.table["target"]["sd_max"], result.situation, start)


if __name__ == "__main__":
    if len(sys.argv) > 1:
        folder = Path(sys.argv[1])
        folder.mkdir(parents=True, exist_ok=True)
        main(folder)
    else:
        with tempfile.TemporaryDirectory() as folder:
            main(Path(folder))
