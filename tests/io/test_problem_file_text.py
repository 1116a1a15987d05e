"""Problem files as editors write them: a byte-order mark, and solver tolerances past
the bound where the answer can still be certified."""

from __future__ import annotations

import pytest

from helpers import PLANAR2R_REST as BODY
from kinoreach.io.problem_file import ProblemFileError, load_problem_file


def test_a_byte_order_mark_is_not_part_of_the_toml(tmp_path):
    # Windows editors write UTF-8 with a BOM; the TOML parser saw an invalid statement
    f = tmp_path / "bom.toml"
    f.write_bytes(b"\xef\xbb\xbf" + BODY.encode())
    spec = load_problem_file(f)
    assert spec.robot.name == "planar2r" and spec.target.s == 1.0


@pytest.mark.parametrize(("key", "value"), [("rtol", "0.5"), ("atol", "10"), ("rtol", "2e-6")])
def test_solver_tolerances_past_the_certified_bound_are_refused(tmp_path, key, value):
    # the boundary's integration error must stay below the epsilon offset
    f = tmp_path / "tol.toml"
    f.write_text(BODY + f"[solver]\n{key} = {value}\n")
    with pytest.raises(ProblemFileError, match=f"solver.{key}: must be <= 1e-06") as err:
        load_problem_file(f)
    assert err.value.field == f"solver.{key}"


def test_solver_tolerances_at_the_bound_are_kept(tmp_path):
    f = tmp_path / "tol.toml"
    f.write_text(BODY + "[solver]\nrtol = 1e-6\natol = 1e-6\n")
    spec = load_problem_file(f)
    assert (spec.solver.rtol, spec.solver.atol) == (1e-6, 1e-6)
