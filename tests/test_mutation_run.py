"""tests/mutation/run.py's targets (``make mutate``) point at code that exists: a function
that moved or was renamed leaves a scope behind, and the full run then stops at that target
(two did: ``RtdeRobot._check_faults`` moved into the session, ``_rrt._edge`` went)."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import pytest

_spec = importlib.util.spec_from_file_location(
    "urctl_mutation_run", Path(__file__).parent / "mutation" / "run.py"
)
assert _spec is not None and _spec.loader is not None
mutation = importlib.util.module_from_spec(_spec)
sys.modules[_spec.name] = mutation  # dataclasses look their module up by name
_spec.loader.exec_module(mutation)


@pytest.mark.parametrize("target", mutation.TARGETS + mutation.CI_TARGETS, ids=lambda t: t.name)
def test_every_target_resolves(target: mutation.Target) -> None:
    path = mutation.ROOT / target.module
    assert path.is_file(), target.module
    for test in target.tests:
        assert (mutation.ROOT / test).is_file(), test
    if target.scope:
        ranges = mutation.line_ranges(path, target.scope)  # SystemExit on a missing name
        assert len(ranges) == len(target.scope)
        for r in ranges:
            a, b = (int(v) for v in r.split("-"))
            assert 1 <= a <= b
