"""Fuzz target ``problem_bytes``: targets.run_problem_bytes says what one input does; README.md how to run."""

import _harness

if __name__ == "__main__":
    _harness.main("problem_bytes")
