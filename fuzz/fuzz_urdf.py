"""Fuzz target ``urdf``: targets.run_urdf says what one input does; README.md how to run."""

import _harness

if __name__ == "__main__":
    _harness.main("urdf", _harness.xml_mutator)
