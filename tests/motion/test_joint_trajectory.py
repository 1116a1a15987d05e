"""The one JointTrajectory writer (kinoreach.motion.joint_trajectory): its JSON is
``json.dumps(doc, indent=1)`` and its YAML PyYAML's ``safe_dump(doc, sort_keys=False)``,
byte for byte, whichever way a text is made (template from the sampled rows, the
block emitter, PyYAML itself for what the emitter does not write)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import kinoreach as kr
from kinoreach.motion import joint_trajectory as jt

yaml = pytest.importorskip("yaml")

README = kr.Target(0.9, 2.0, 4.0)


@pytest.fixture(scope="module")
def fast(ur5_problem):
    return kr.reach_avoid_set(ur5_problem, README, 0.01).fastest([0.1, 2.0])


def test_public_names_live_in_their_modules():
    from kinoreach.motion import path_trajectory, profiles
    from kinoreach.plan.chain import ChainTrajectory

    assert kr.PathTrajectory is path_trajectory.PathTrajectory
    assert kr.fastest is profiles.fastest
    assert kr.read_joint_trajectory is jt.read_joint_trajectory
    # one export for every motion sampled in time
    assert issubclass(kr.PathTrajectory, jt.Exportable) and issubclass(ChainTrajectory, jt.Exportable)


def test_files_are_json_dumps_and_safe_dump(fast, tmp_path):
    doc = fast.to_joint_trajectory(1e-3)
    assert doc == jt.joint_trajectory_document(fast, 1e-3)
    assert fast.write_json(tmp_path / "a.json", 1e-3).read_text() == json.dumps(doc, indent=1)
    assert fast.write_yaml(tmp_path / "a.yaml", 1e-3).read_text() == \
        yaml.safe_dump(doc, sort_keys=False)
    # libyaml's reader gives the same document back
    assert yaml.load((tmp_path / "a.yaml").read_text(), Loader=yaml.CSafeLoader) == doc


def test_the_template_and_the_emitter_write_the_same_texts(fast):
    doc = fast.to_joint_trajectory(1e-2)
    texts = jt.path_joint_trajectory_texts(fast, 1e-2)
    assert texts == jt.joint_trajectory_texts(doc)
    assert texts == (jt.to_json_text(doc), jt.to_yaml_text(doc))
    assert texts == (json.dumps(doc, indent=1), yaml.safe_dump(doc, sort_keys=False))


@pytest.mark.parametrize("doc", [
    {"joint_names": ["j1", "x:y"], "points": [{"positions": [1e-05, -0.0, 5e-324, 1e22],
                                                "time_from_start": {"sec": 0, "nanosec": 7}}]},
    {"a": [math.inf, -math.inf, math.nan, 1.5e300], "b": {"c": [1, True, None]}, "d": {}},
    {"joint_names": ["yes", "two words", "1"]},  # strings PyYAML quotes: its own text
    {"list": [[1, 2]], "empty": []},
])
def test_to_yaml_text_is_safe_dump(doc):
    assert jt.to_yaml_text(doc) == yaml.safe_dump(doc, sort_keys=False)


def test_point_times_round_to_the_nanosecond_and_carry_into_seconds():
    t = np.array([0.0, 0.9999999999996, 1.5, 2.0000000004])
    zeros = np.zeros((t.size, 2))
    rows, times = jt.point_rows({"t": t, "q": zeros + 1.0, "qd": zeros + 2.0,
                                 "qdd": zeros + 3.0, "tau": zeros + 4.0})
    assert times == [(0, 0), (1, 0), (1, 500_000_000), (2, 0)]
    assert rows.tolist()[0] == [1.0, 1.0, 2.0, 2.0, 3.0, 3.0, 4.0, 4.0]


def test_a_file_that_is_no_joint_trajectory_names_the_file(tmp_path):
    path = tmp_path / "x.yaml"
    path.write_text("joint_names: [a]\npoints: [{positions: [1.0]}]\n")
    with pytest.raises(kr.InvalidInputError, match="is not a JointTrajectory") as info:
        jt.read_joint_trajectory(path)
    assert info.value.field == "path" and str(path) in str(info.value)
