"""Keeps tests/regressions/cases.py complete: every test function of this folder is
named by a row, every row names functions that exist and data files that exist, and
each collected test carries its cases' ids and reasons (``item.user_properties``)."""

from __future__ import annotations

from pathlib import Path

import pytest

from regressions.cases import CASES

HERE = Path(__file__).resolve().parent
DATA = HERE.parent / "data"
ROOT = HERE.parents[1]


def _problems() -> list[str]:
    """What is wrong with the table itself (ids, data files)."""
    out = []
    ids = [c.id for c in CASES]
    out += [f"case id {i!r} is repeated" for i in sorted({i for i in ids if ids.count(i) > 1})]
    for c in CASES:
        for part in c.data.replace(";", " ").split():
            if part.endswith(".csv"):
                where = ROOT / part if "/" in part else DATA / part
                if not where.is_file():
                    out.append(f"case {c.id!r}: data file {part!r} does not exist")
        if not c.tests or not c.why:
            out.append(f"case {c.id!r}: no test or no reason")
    return out


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    by_test: dict[str, list[str]] = {}
    for c in CASES:
        for t in c.tests:
            by_test.setdefault(t, []).append(c.id)
    why = {c.id: c.why for c in CASES}
    problems = _problems()
    modules = {}
    for item in items:
        if not isinstance(item, pytest.Function) or item.path.parent != HERE:
            continue
        key = f"{item.path.stem}::{item.originalname}"
        modules[item.path.stem] = item.module
        if key not in by_test:
            problems.append(f"{key} is in no row of tests/regressions/cases.py")
            continue
        for case in by_test[key]:
            item.user_properties.append(("regression", f"{case}: {why[case]}"))
    for key in by_test:
        module, name = key.split("::")
        if module in modules and not hasattr(modules[module], name):
            problems.append(f"cases.py names {key}, which does not exist")
    if problems:
        raise pytest.UsageError("tests/regressions/cases.py:\n  " + "\n  ".join(problems))
