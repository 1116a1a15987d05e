"""What every fuzz_<target>.py shares: the contract check, the findings, the mutators.

The contract: an input either succeeds (with a result free of NaN) or raises a
:class:`kinoreach.errors.KinoreachError`. Any other exception is a *finding*: it is
recorded once per signature (exception type and the innermost kinoreach function it
came from) under ``$KINOREACH_FUZZ_FINDINGS/<target>/`` (default ``fuzz/findings``),
the reproducer next to its traceback, and fuzzing goes on so that one run finds more
than one bug. Signatures listed in ``fuzz/known_findings.txt`` (each with its xfail
case in tests/test_fuzz_regressions.py) are reported once as known and not saved.
Hangs (``-timeout``), memory blow-ups (``-rss_limit_mb``) and crashes of native code
stop libFuzzer itself, which then writes its own ``crash-``/``timeout-``/``oom-``
file under the same directory (``-artifact_prefix``, set by run_all.sh).

Without sanitizers a segfault in native code (Pinocchio, urdfdom) kills the process
before libFuzzer can save the input, so with ``KINOREACH_FUZZ_LAST=<file>`` every input
is first written to that file (run_all.sh keeps it as ``crash-last-input``).

``KINOREACH_FUZZ_STOP=1`` re-raises the first finding instead (libFuzzer then stops
and saves the input as a crash file).
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import random
import sys
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import atheris

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "src"))  # the package of this tree, not an installed one

with atheris.instrument_imports(include=["kinoreach", "targets", "tomllib", "csv", "json", "yaml"]):
    import tomllib  # noqa: F401

    import targets
    import yaml  # noqa: F401  (read_joint_trajectory imports it on first use)

    # the modules the targets reach, imported here so that they are instrumented
    import kinoreach.errors
    import kinoreach.io.problem_file
    import kinoreach.model.catalog
    import kinoreach.model.check
    import kinoreach.model.limits
    import kinoreach.model.loading
    import kinoreach.model.path
    import kinoreach.model.robot
    import kinoreach.motion.joint_trajectory
    import kinoreach.xset.problem  # noqa: F401


from kinoreach.errors import KinoreachError  # noqa: E402

FINDINGS = Path(os.environ.get("KINOREACH_FUZZ_FINDINGS", HERE / "findings"))
KNOWN_FILE = HERE / "known_findings.txt"


def signature(exc: BaseException) -> str:
    """``Type@file:function`` of the innermost frame in kinoreach (else the innermost
    frame): stable across edits of unrelated lines, distinct per bug site."""
    if isinstance(exc, targets.NaNResult):  # one per result probed, not one for all
        return "NaNResult@" + "".join(c if c.isalnum() else "_" for c in exc.what)
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if f"{os.sep}kinoreach{os.sep}" in f.filename]
    frame = (ours or frames or [None])[-1]
    where = "?" if frame is None else (
        f"{Path(frame.filename).parent.name}/{Path(frame.filename).name}:{frame.name}")
    return f"{type(exc).__name__}@{where}"


def known(target: str) -> set[str]:
    if not KNOWN_FILE.is_file():
        return set()
    out = set()
    for line in KNOWN_FILE.read_text().splitlines():
        parts = line.split("#")[0].split()
        if len(parts) == 2 and parts[0] == target:
            out.add(parts[1])
    return out


class Contract:
    """The TestOneInput of one target: run, classify, record."""

    def __init__(self, target: str) -> None:
        self.target = target
        self.run: Callable[[bytes], None] = targets.TARGETS[target]
        self.known = known(target)
        self.seen: set[str] = set()
        self.stop = os.environ.get("KINOREACH_FUZZ_STOP") == "1"
        last = os.environ.get("KINOREACH_FUZZ_LAST")
        self.last = Path(last) if last else None

    def __call__(self, data: bytes) -> None:
        if self.last is not None:  # a native crash kills the process before libFuzzer saves it
            self.last.write_bytes(data)
        try:
            self.run(data)
        except KinoreachError:
            return
        except Exception as exc:  # the finding (MemoryError, RecursionError included)
            if self.stop:
                raise
            self.record(data, exc)

    def record(self, data: bytes, exc: Exception) -> None:
        sig = signature(exc)
        if sig in self.seen:
            return
        self.seen.add(sig)
        if sig in self.known:
            print(f"KNOWN FINDING {self.target} {sig}", file=sys.stderr, flush=True)
            return
        out = FINDINGS / self.target
        out.mkdir(parents=True, exist_ok=True)
        name = f"{sig.replace('/', '.').replace(':', '.')}-{hashlib.sha1(data).hexdigest()[:12]}"
        (out / name).write_bytes(data)
        (out / f"{name}.txt").write_text(
            f"{sig}\n{type(exc).__name__}: {exc}\n\n"
            + "".join(traceback.format_exception(exc)))
        print(f"NEW FINDING {self.target} {sig}: {type(exc).__name__}: {str(exc)[:200]}\n"
              f"  reproducer: {out / name}", file=sys.stderr, flush=True)


def main(target: str, mutator: Callable[[bytes, int, int], bytes] | None = None) -> None:
    """Start libFuzzer on ``target`` (argv: corpus directories and libFuzzer flags)."""
    kw: dict[str, Any] = {} if mutator is None else {"custom_mutator": mutator}
    atheris.Setup(sys.argv, Contract(target), **kw)
    atheris.Fuzz()


# ------------------------------------------------------------- structured mutation
#: numbers that break readers: zeros, signs, subnormals, overflow, non-finite
INTERESTING_FLOATS = (0.0, -0.0, 1.0, -1.0, 0.5, 1e-300, 5e-324, 1e-9, 1e9, 1.000000001e9,
                      -1e9, 1e15, 1e300, -1e300, 1.7976931348623157e308, math.inf, -math.inf,
                      math.nan)
INTERESTING_INTS = (0, 1, -1, 2, 3, 63, 64, 65, 100_000, 100_001, 2**31, 2**63, -(2**63),
                    10**400)
INTERESTING_STRINGS = ("", "robot", "none", "line", "spline", "arc", "uniform", "chord",
                       "centripetal", "theorem1", "fastest", "duration", "tool0", "tip",
                       "planar2r", "ur5", "arm.urdf", "wp.csv", "shoulder_pan_joint", "j1",
                       "\x00", "é", "x" * 300)


def mutate_value(value: Any, rng: random.Random, depth: int = 0) -> Any:
    """A random change of one value of a parsed document (recursing into a random
    child of a table or an array)."""
    # mostly into a container (the values that matter sit 3-5 levels deep in a
    # JointTrajectory), sometimes the container itself replaced
    r = rng.random()
    if isinstance(value, dict) and value and r < 0.88 and depth < 6:
        key = rng.choice(list(value))
        op = rng.random()
        if op < 0.1:
            del value[key]
        elif op < 0.15:
            value[rng.choice(INTERESTING_STRINGS[:20]) or "x"] = value[key]
        else:
            value[key] = mutate_value(value[key], rng, depth + 1)
        return value
    if isinstance(value, list) and value and r < 0.88 and depth < 6:
        k = rng.randrange(len(value))
        op = rng.random()
        if op < 0.1:
            del value[k]
        elif op < 0.2:
            value.insert(k, json.loads(json.dumps(value[k], allow_nan=True)))
        else:
            value[k] = mutate_value(value[k], rng, depth + 1)
        return value
    return random_scalar(value, rng)


def random_scalar(value: Any, rng: random.Random) -> Any:
    r = rng.random()
    if r < 0.1:
        return rng.choice((math.nan, math.inf, -math.inf))
    if isinstance(value, bool) or r < 0.15:
        return rng.choice([True, False, "true", 1])
    if isinstance(value, (int, float)) and r < 0.85:
        op = rng.random()
        if op < 0.4:
            return rng.choice(INTERESTING_FLOATS + INTERESTING_INTS)
        if op < 0.6:
            return -value
        if op < 0.8:
            return value * rng.choice((1e-12, 1e-3, 0.5, 2.0, 10.0, 1e6, 1e12))
        return value + rng.choice((1e-12, 1e-6, 1.0, -1.0, 1e-300))
    if isinstance(value, str) and r < 0.6:
        return rng.choice(INTERESTING_STRINGS)
    choices: list[Any] = [rng.choice(INTERESTING_FLOATS), rng.choice(INTERESTING_INTS),
                          rng.choice(INTERESTING_STRINGS), [], [[]], {}, [value],
                          [value, value], [0.0] * rng.choice((1, 2, 3, 6, 7))]
    return rng.choice(choices)


def toml_dumps(doc: dict[str, Any]) -> str:
    """A TOML rendering of a parsed document: top-level tables as ``[section]``,
    deeper ones inline (enough for problem files; a value TOML cannot spell, like a
    non-table top level, is written as a key ``value = ...``)."""
    lines = []
    for key, value in doc.items():
        if not isinstance(value, dict):
            lines.append(f"{_toml_key(key)} = {_toml_value(value)}")
    for key, value in doc.items():
        if isinstance(value, dict):
            lines.append(f"[{_toml_key(key)}]")
            lines.extend(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items())
    return "\n".join(lines) + "\n"


def _toml_key(key: str) -> str:
    return key if key and all(c.isalnum() or c in "_-" for c in key) else json.dumps(key)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a JSON string is a TOML basic string
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}" for k, v in value.items()) + "}"
    return json.dumps(str(value))


def toml_mutator(data: bytes, max_size: int, seed: int) -> bytes:
    """Mostly structured (parse, change a few values, re-render), sometimes
    libFuzzer's byte mutation (which also repairs inputs that do not parse)."""
    import tomllib

    rng = random.Random(seed)
    if rng.random() < 0.15:
        return atheris.Mutate(data, max_size)
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except Exception:
        return atheris.Mutate(data, max_size)
    try:
        for _ in range(rng.choice((1, 1, 1, 2, 3))):
            new = mutate_value(doc, rng)
            doc = new if isinstance(new, dict) else doc  # TOML's top level is a table
        out = toml_dumps(doc).encode("utf-8")
    except Exception:  # e.g. an integer beyond the float range scaled
        return atheris.Mutate(data, max_size)
    return out[:max_size] if len(out) > max_size else out


def xml_mutator(data: bytes, max_size: int, seed: int) -> bytes:
    """URDF mutations on the element tree: an attribute's number replaced by an
    interesting one or one of its numbers scaled, an attribute deleted, an element
    deleted or duplicated, a joint's type or a link reference changed; sometimes
    libFuzzer's byte mutation."""
    import xml.etree.ElementTree as ET

    rng = random.Random(seed)
    if rng.random() < 0.1:
        return atheris.Mutate(data, max_size)
    try:
        root = ET.fromstring(data)
    except Exception:
        return atheris.Mutate(data, max_size)
    try:
        for _ in range(rng.choice((1, 1, 2, 3))):
            _mutate_element(root, rng)
        out = ET.tostring(root)
    except Exception:
        return atheris.Mutate(data, max_size)
    return out[:max_size] if len(out) > max_size else out


_JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed", "floating", "planar", "spherical",
                "bogus", "")


def _mutate_element(root: Any, rng: random.Random) -> None:
    elems = list(root.iter())
    parents = {c: p for p in elems for c in p}
    el = rng.choice(elems)
    op = rng.random()
    if op < 0.55 and el.attrib:
        key = rng.choice(list(el.attrib))
        el.set(key, _mutate_attr(el.get(key), key, root, rng))
    elif op < 0.62 and el.attrib:
        del el.attrib[rng.choice(list(el.attrib))]
    elif op < 0.72 and el in parents:
        parents[el].remove(el)
    elif op < 0.82 and el in parents:
        import copy

        parents[el].append(copy.deepcopy(el))
    elif op < 0.9:
        joints = root.findall("joint")
        if joints:
            rng.choice(joints).set("type", rng.choice(_JOINT_TYPES))
    else:
        links = [ln.get("name", "") for ln in root.findall("link")] + ["nowhere", ""]
        refs = root.findall("joint/parent") + root.findall("joint/child")
        if refs:
            rng.choice(refs).set("link", rng.choice(links))


def _mutate_attr(text: str | None, key: str, root: Any, rng: random.Random) -> str:
    parts = (text or "").split()
    nums = []
    for p in parts:
        try:
            nums.append(float(p))
        except ValueError:
            nums.append(None)
    r = rng.random()
    if parts and all(n is not None for n in nums) and r < 0.85:
        k = rng.randrange(len(parts))
        x = nums[k]
        assert x is not None
        op = rng.random()
        if op < 0.45:
            new = rng.choice(INTERESTING_FLOATS + (2.0, 10.0, 1e-6))
        elif op < 0.7:
            new = x * rng.choice((-1.0, 0.0, 1e-9, 1e-3, 10.0, 1e6, 1e30))
        else:
            new = x + rng.choice((-1.0, 1.0, 1e-12))
        parts[k] = repr(new) if rng.random() < 0.8 else rng.choice(("nan", "inf", "-inf", "1e999",
                                                                    "0x10", "1,5", "", "e"))
        if rng.random() < 0.1:
            parts = parts[:-1] if rng.random() < 0.5 else parts + ["0"]
        return " ".join(parts)
    return rng.choice(("", "0", "1 2", "x", "nan", "j1", "l1", "base", "  ", "1 0 0 0"))


def document_mutator(data: bytes, max_size: int, seed: int) -> bytes:
    """JSON or YAML documents (by the reader's own suffix rule): parsed, a few values
    changed, rendered again in the same language; sometimes libFuzzer's byte mutation."""
    import yaml

    rng = random.Random(seed)
    if rng.random() < 0.15:
        return atheris.Mutate(data, max_size)
    is_json = targets.trajectory_suffix(data) == ".json"
    try:
        text = data.decode("utf-8")
        doc = json.loads(text) if is_json else yaml.safe_load(text)
    except Exception:
        return atheris.Mutate(data, max_size)
    try:
        for _ in range(rng.choice((1, 1, 2, 3))):
            new = mutate_value(doc, rng)
            # a document replaced by a scalar is one branch of the reader, found at once;
            # staying a table keeps the time on the values inside
            doc = new if isinstance(new, dict) or not isinstance(doc, dict) else doc
        out = (json.dumps(doc) if is_json else yaml.safe_dump(doc, sort_keys=False)).encode()
    except Exception:
        return atheris.Mutate(data, max_size)
    return out[:max_size] if len(out) > max_size else out


def waypoint_mutator(data: bytes, max_size: int, seed: int) -> bytes:
    """CSV: a cell replaced by an interesting number or word, a row or column
    deleted or duplicated, the delimiter changed. ``.npy``: the array loaded, a value,
    the shape or the dtype changed, saved again. Sometimes libFuzzer's byte mutation."""
    rng = random.Random(seed)
    if rng.random() < 0.2:
        return atheris.Mutate(data, max_size)
    try:
        out = _mutate_npy(data, rng) if data.startswith(b"\x93NUMPY") else _mutate_csv(data, rng)
    except Exception:
        out = None
    if out is None:
        return atheris.Mutate(data, max_size)
    return out[:max_size] if len(out) > max_size else out


def _mutate_npy(data: bytes, rng: random.Random) -> bytes | None:
    import io

    import numpy as np

    try:
        arr = np.load(io.BytesIO(data), allow_pickle=False)
    except Exception:
        return None
    op = rng.random()
    if op < 0.4 and arr.size:
        arr = arr.astype(float) if arr.dtype.kind not in "fc" else arr.copy()
        arr.flat[rng.randrange(arr.size)] = rng.choice(INTERESTING_FLOATS)
    elif op < 0.55:
        arr = arr.ravel() if rng.random() < 0.5 else arr.reshape((1,) + arr.shape)
    elif op < 0.7:
        arr = arr[: rng.randrange(max(arr.shape[0], 1) + 1)] if arr.ndim else arr
    elif op < 0.85:
        kinds = ("<f4", ">f8", "<i8", "u1", "?", "<c16", "<U4", "<M8[s]", "<f2")
        try:
            arr = arr.astype(rng.choice(kinds))
        except Exception:
            return None
    else:
        arr = np.concatenate([arr, arr]) if arr.ndim else arr
    buf = io.BytesIO()
    np.save(buf, arr, allow_pickle=False)
    return buf.getvalue()


def _mutate_csv(data: bytes, rng: random.Random) -> bytes | None:
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return None
    delim = next((d for d in (",", ";", "\t") if d in text), " ")
    rows = [ln.split(delim) for ln in text.splitlines()]
    if not rows:
        return None
    op = rng.random()
    k = rng.randrange(len(rows))
    if op < 0.5 and rows[k]:
        j = rng.randrange(len(rows[k]))
        words = ("nan", "inf", "-inf", "1e999", "", " ", "# x", "q1", "j1", "j2", "1_0", "0x1",
                 "١", "1e-320", "True")
        rows[k][j] = (repr(rng.choice(INTERESTING_FLOATS)) if rng.random() < 0.6
                      else rng.choice(words))
    elif op < 0.6:
        del rows[k]
    elif op < 0.7:
        rows.insert(k, list(rows[k]))
    elif op < 0.8 and rows[k]:
        j = rng.randrange(len(rows[k]))
        for r in rows:
            if j < len(r):
                del r[j]
    elif op < 0.9:
        delim = rng.choice((",", ";", "\t", " ", ", ", "|"))
    else:
        rows[k] = rows[k] + [rng.choice(("0", "1", "", "x"))]
    return ("\n".join(delim.join(r) for r in rows) + "\n").encode("utf-8")
