"""The suite runs on the stack it was validated on: every package sbtv and its test extra
need, transitively, is installed at the version ``requirements.lock`` pins.

The README's test command installs through the lock (``pip install -c requirements.lock``)
into a fresh venv, and ``.ci/run`` runs that same command, so a newcomer and CI resolve the
same versions; this test is what makes a drift (a new mypy, a new CasADi) fail loudly
instead of showing up as a lint error or a golden value off by 1e-4.
"""

from __future__ import annotations

import re
from importlib import metadata
from pathlib import Path

from packaging.requirements import Requirement

ROOT = Path(__file__).resolve().parents[1]
LOCK = ROOT / "requirements.lock"
FIX = ("install the locked stack with the README's test command (a fresh venv and "
       "pip install -c requirements.lock -e \".[test]\")")


def _canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def _lock() -> dict[str, str]:
    pins: dict[str, str] = {}
    for k, line in enumerate(LOCK.read_text().splitlines(), 1):
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        m = re.fullmatch(r"([A-Za-z0-9_.\-]+)==([^\s;]+)", line)
        assert m, f"requirements.lock:{k}: expected 'name==version', got {line!r}"
        pins[_canonical(m[1])] = m[2]
    return pins


def _needed(root: str, extras: set[str]) -> dict[str, str]:
    """Installed distributions that ``root[extras]`` needs, transitively (name -> version)."""
    seen: dict[str, str] = {}
    todo: list[tuple[str, set[str]]] = [(root, extras)]
    while todo:
        name, ext = todo.pop()
        dist = metadata.distribution(name)
        for spec in dist.requires or []:
            req = Requirement(spec)
            if req.marker is not None and not any(
                    req.marker.evaluate({"extra": e}) for e in (ext or {""})):
                continue
            key = _canonical(req.name)
            if key in seen:
                continue
            seen[key] = metadata.version(req.name)
            todo.append((req.name, set(req.extras)))
    return seen


def test_lock_file_is_well_formed_and_pins_the_numerical_stack():
    pins = _lock()
    for pkg in ("casadi", "numpy", "scipy", "mypy", "ruff", "pytest", "qpsolvers", "daqp"):
        assert pkg in pins, f"requirements.lock does not pin {pkg}"


def test_installed_versions_are_the_locked_ones():
    pins = _lock()
    needed = _needed("sbtv", {"test"})
    missing = sorted(set(needed) - set(pins))
    assert not missing, f"requirements.lock misses {missing}: regenerate it (its header)"
    drift = {n: (v, pins[n]) for n, v in needed.items() if pins[n] != v}
    assert not drift, ("installed versions differ from requirements.lock "
                       f"(installed, locked): {drift}; {FIX}")


def test_ci_runs_the_readme_test_command():
    readme = (ROOT / "README.md").read_text()
    blocks = re.findall(r"```bash\n(.*?)\n```", readme, flags=re.S)
    tests_cmd = [b for b in blocks if "pytest" in b and "pip install" in b]
    assert len(tests_cmd) == 1, "the README carries one install-and-test command"
    ci = [ln for ln in (ROOT / ".ci" / "run").read_text().splitlines()
          if not ln.lstrip().startswith("#")]
    assert tests_cmd[0].strip() in ci, ".ci/run must run the README's test command verbatim"
    assert "requirements.lock" in tests_cmd[0], "the test command installs through the lock"
