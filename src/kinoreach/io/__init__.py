"""Outputs and inputs: problem files (TOML), result.json, trajectory.csv."""

from .._util.files import atomic_write
from .export import trajectory_csv
from .outputs import write_outputs
from .problem_file import ProblemFileError, ProblemSpec, build, load_problem_file, parse_problem

__all__ = ["ProblemFileError", "ProblemSpec", "atomic_write", "build", "load_problem_file",
           "parse_problem", "trajectory_csv", "write_outputs"]
