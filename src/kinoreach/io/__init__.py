"""Outputs and inputs: problem files (TOML), result.json, trajectory.csv."""

from .export import atomic_write, trajectory_csv, write_outputs
from .problem_file import ProblemFileError, ProblemSpec, build, load_problem_file, parse_problem

__all__ = ["ProblemFileError", "ProblemSpec", "atomic_write", "build", "load_problem_file",
           "parse_problem", "trajectory_csv", "write_outputs"]
