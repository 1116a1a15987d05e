"""joint_trajectory.yaml is written without PyYAML's emitter for plain documents: the
text must be PyYAML's ``safe_dump(doc, sort_keys=False)`` byte for byte."""

from __future__ import annotations

import math

import pytest

import kinoreach as kr
from kinoreach.motion import joint_trajectory as jt

yaml = pytest.importorskip("yaml")

ODD = [0.1, -1e-17, 3.0, math.inf, -math.inf, math.nan, 1e17, -0.0, 0.0, 5e-324, 1e16,
       123456789012345678.0, 1.5e300, -2.5e-7, 1.0]


def _fast(doc) -> bool:
    return jt._yaml_block(doc, 0, [], {})


def test_plain_document_with_odd_floats_takes_the_fast_path_and_matches():
    doc = {"joint_names": ["j1", "wrist_3_joint", "a-b", "x:y"],
           "points": [{"positions": ODD, "velocities": [], "time_from_start":
                       {"sec": 3, "nanosec": 999999999}, "extra": {}},
                      {"positions": [-1, 2, True, False, None]}],
           "nested": {"a": {"b": [1.25, -3]}, "c": 7}}
    assert _fast(doc)
    assert jt.to_yaml_text(doc) == yaml.safe_dump(doc, sort_keys=False)


def test_finite_float_lists_are_written_at_once_and_match():
    """A list of finite floats is joined in one go (bare exponents get ".0")."""
    doc = {"points": [{"positions": [1e-05, -1e16, 1.5e-07, 0.1, 2.0, -0.0, 5e-324, 1e22],
                       "effort": [-3e-300]}], "top": [1e-05, 7.0]}
    assert _fast(doc)
    assert jt.to_yaml_text(doc) == yaml.safe_dump(doc, sort_keys=False)


def test_plain_words_are_what_pyyaml_writes_plain():
    """Words taken as plain without asking PyYAML (joint names, keys) are plain to it;
    the YAML 1.1 booleans and nulls among them are not."""
    import random
    import string

    rng = random.Random(5)
    first, rest = string.ascii_letters + "_", string.ascii_letters + string.digits + "_"
    words = ["".join([rng.choice(first)] + [rng.choice(rest) for _ in range(rng.randrange(8))])
             for _ in range(3000)]
    words += sorted(jt._YAML_WORDS) + ["y", "n", "Y", "N", "nan", "inf", "NaN", "_", "x" * 60,
                                           "x" * 61, "wrist_3_joint", "E", "e1", "True_"]
    for w in words:
        doc = {w: [w]}
        assert jt.to_yaml_text(doc) == yaml.safe_dump(doc, sort_keys=False), w
        assert (_fast(doc) and bool(jt._PLAIN_WORD.match(w))) == (
            yaml.safe_dump(w) in (w + "\n", w + "\n...\n") and len(w) <= 60), w


@pytest.mark.parametrize("doc", [
    {"joint_names": ["yes", "1", "~", "null"]},  # strings PyYAML quotes
    {"note": "two words"}, {"list": [[1, 2]]}, {3: "int key"},
    {"s": "x" * 100}, {"empty": {}}])
def test_other_documents_fall_back_to_pyyaml(doc):
    assert jt.to_yaml_text(doc) == yaml.safe_dump(doc, sort_keys=False)


def test_a_joint_trajectory_matches(ur5_problem):
    ras = kr.reach_avoid_set(ur5_problem, kr.Target(0.9, 2.0, 4.0), 0.01)
    doc = ras.fastest([0.1, 2.0]).to_joint_trajectory(1e-3)
    assert _fast(doc)
    assert jt.to_yaml_text(doc) == yaml.safe_dump(doc, sort_keys=False)
