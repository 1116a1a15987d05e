"""Fuzz target ``problem``: targets.run_problem says what one input does; README.md how to run."""

import _harness

if __name__ == "__main__":
    _harness.main("problem", _harness.toml_mutator)
