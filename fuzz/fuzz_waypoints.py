"""Fuzz target ``waypoints``: targets.run_waypoints says what one input does; README.md how to run."""

import _harness

if __name__ == "__main__":
    _harness.main("waypoints", _harness.waypoint_mutator)
