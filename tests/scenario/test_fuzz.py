"""Fuzzing the shipped scenario and sweep files (hypothesis, derandomized, bounded): every
mutation of types, numbers, non-finite values, strings, structure or bytes is either a valid
file or one short error line with exit code 2, never a traceback, and nothing is written."""

import contextlib
import io
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cosim.cli import main
from cosim.scenario.loader import ScenarioError
from cosim.sweep import load

ROOT = Path(__file__).resolve().parents[2]
SCENARIOS = sorted((ROOT / "scenarios").glob("*.yaml"))
SWEEPS = sorted((ROOT / "scenarios" / "sweeps").glob("*.yaml"))
# No deadline: on a shared machine one example can take seconds (the first builds the FMUs), and a
# timing bound would make the test flaky; the dedicated tests bound the slow inputs (alias bomb, FIFO).
FUZZ = settings(max_examples=150, deadline=None, derandomize=True, database=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

HOSTILE = st.one_of(
    st.sampled_from([math.inf, -math.inf, math.nan, 1e-300, -1e308, 1e308, 0, -1, 2**64, True, False, None, "",
                     "../../x", "/abs/path", "/dev/zero", "a/b", ".", "n" * 10_000, "é", "1e3", [], {}, [[[[]]]],
                     {"k": {"k": {"k": None}}}, [0] * 50]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**70), max_value=2**70),
    st.text(max_size=20),
    st.lists(st.one_of(st.floats(), st.integers(), st.text(max_size=5)), max_size=4),
    st.dictionaries(st.text(max_size=8), st.one_of(st.floats(), st.integers(), st.none()), max_size=3),
)
TOKENS = ["1e400", "-1e400", ".inf", "-.inf", ".nan", "1e-300", "0", "-0.0", "true", "null", "~", "0x1F", "'1'",
          "1_000", "[]", "{}", "*x", "&x", "!!python/object:os.system", "!!binary aGk=", "? a", "<<: {}", "- -", ":",
          "'", '"', "\t", "\\", "\x00", "\x85", "\ufeff", "é"]


def paths(node, prefix=()):
    """Every key path into a YAML data tree, its root included."""
    yield prefix
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, child in items:
        yield from paths(child, prefix + (key,))


def structural(data: dict, draw) -> str:
    """The file with one value replaced, a key removed or added, or a node wrapped in a list."""
    data = yaml.safe_load(yaml.safe_dump(data))  # a deep copy
    path = draw(st.sampled_from(list(paths(data))))
    action = draw(st.sampled_from(["replace", "delete", "add", "wrap"]))
    if not path:
        return yaml.safe_dump(draw(HOSTILE) if action == "replace" else [data])
    parent = data
    for part in path[:-1]:
        parent = parent[part]
    key = path[-1]
    if action == "replace":
        parent[key] = draw(HOSTILE)
    elif action == "delete":
        del parent[key]
    elif action == "add" and isinstance(parent[key], dict):
        parent[key][draw(st.text(max_size=12))] = draw(HOSTILE)
    else:
        parent[key] = [parent[key]]
    return yaml.safe_dump(data, allow_unicode=True)


def textual(text: str, draw) -> bytes:
    """The file with a token put in, bytes inserted, a line doubled, cut short, or re-encoded."""
    action = draw(st.sampled_from(["token", "bytes", "double", "truncate", "latin-1", "bomb", "deep"]))
    lines = text.splitlines(keepends=True)
    where = draw(st.integers(0, len(text)))
    if action == "token":  # in place of a value, or anywhere
        value_lines = [i for i, line in enumerate(lines) if ": " in line and not line.lstrip().startswith("#")]
        i = draw(st.sampled_from(value_lines))
        key = lines[i].split(": ", 1)[0]
        lines[i] = f"{key}: {draw(st.sampled_from(TOKENS))}\n"
        return "".join(lines).encode("utf-8")
    if action == "bytes":
        return text.encode("utf-8")[:where] + draw(st.binary(min_size=1, max_size=8)) + text.encode("utf-8")[where:]
    if action == "double":
        i = draw(st.integers(0, len(lines) - 1))
        return "".join(lines[: i + 1] + lines[i:]).encode("utf-8")
    if action == "truncate":
        return text[:where].encode("utf-8")
    if action == "latin-1":
        return (text + "description: caf\xe9\n").encode("latin-1")
    if action == "bomb":
        bomb = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
        bomb += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 10)}]" for i in range(1, 9)]
        return (text + "\n".join(bomb) + "\n").encode("utf-8")
    return (text + "deep: " + "[" * 200 + "]" * 200 + "\n").encode("utf-8")


@st.composite
def mutated(draw, files):
    file = draw(st.sampled_from(files))
    text = file.read_text(encoding="utf-8")
    if draw(st.booleans()):
        return file, structural(yaml.safe_load(text), draw).encode("utf-8")
    return file, textual(text, draw)


def check(code: int, err: str) -> None:
    """A valid file, or exit code 2 and one short line (a warning line may come before it)."""
    assert "Traceback" not in err, err
    if code == 0:
        return
    lines = [line for line in err.strip().splitlines() if ": warning: " not in line]
    assert code == 2, err
    assert len(lines) == 1 and len(lines[0]) < 800 and ": error: " in lines[0], err


@FUZZ
@given(case=mutated(SCENARIOS))
def test_mutated_scenarios_validate_or_fail_in_one_line(tmp_path, case):
    original, content = case
    folder = tmp_path / original.stem
    shutil.rmtree(folder, ignore_errors=True)
    folder.mkdir()
    path = folder / original.name
    path.write_bytes(content)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["validate", str(path)])
    check(code, err.getvalue())
    assert [p.name for p in folder.iterdir()] == [original.name]  # validate writes nothing


@settings(FUZZ, max_examples=60)
@given(case=mutated(SWEEPS))
def test_mutated_sweeps_load_or_fail_in_one_line(tmp_path, case):
    original, content = case
    shutil.rmtree(tmp_path / "s", ignore_errors=True)
    (tmp_path / "s" / "sweeps").mkdir(parents=True)
    for scenario in SCENARIOS:  # the sweeps' bases, at their relative place
        shutil.copy(scenario, tmp_path / "s")
    path = tmp_path / "s" / "sweeps" / original.name
    path.write_bytes(content)
    try:
        load(path, tmp_path / "s" / "out")
    except ScenarioError as error:
        check(error.exit_code, f"cosim sweep: error: {error}\n")
    assert not (tmp_path / "s" / "out").exists()


@pytest.mark.slow
@settings(FUZZ, max_examples=6, deadline=None)
@given(case=mutated(SCENARIOS[1:2]))
def test_mutated_scenarios_run_or_fail_in_one_line(tmp_path, case):
    """A handful through `cosim run` in a subprocess, 10 ms of simulated time."""
    original, content = case
    shutil.rmtree(tmp_path / "r", ignore_errors=True)
    (tmp_path / "r").mkdir()
    path = tmp_path / "r" / original.name
    path.write_bytes(content.replace(b"stop_time: 1.0", b"stop_time: 0.01"))
    out = tmp_path / "r" / "out"
    done = subprocess.run([sys.executable, "-m", "cosim", "run", str(path), "-o", str(out / "x.csv"), "-q"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path / "r")
    if done.returncode == 1:  # a valid scenario whose run failed (an FMU error): one line, partial results kept
        assert "Traceback" not in done.stderr and len(done.stderr.strip().splitlines()) == 1, done.stderr
        return
    check(done.returncode, done.stderr)
    if done.returncode == 2:
        assert not out.exists() and sorted(p.name for p in (tmp_path / "r").iterdir()) == [original.name]
    else:
        assert sorted(p.name for p in out.iterdir()) == ["x.csv", "x.csv.json"]
