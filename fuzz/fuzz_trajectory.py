"""Fuzz target ``trajectory``: targets.run_trajectory says what one input does; README.md how to run."""

import _harness

if __name__ == "__main__":
    _harness.main("trajectory", _harness.document_mutator)
