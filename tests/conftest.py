"""Shared test setup: headless, single-threaded torch so tests behave the same on a 2-core CI machine.

tests/unit/ holds the quick tests; everything under tests/integration/ (the simulator, the gRPC emulator, training,
whole commands) is marked ``slow``: ``python -m pytest -q -m "not slow"`` runs the quick ones alone. tests/support/
holds shared code, importable as ``support.<module>``."""

import os
import sys
from pathlib import Path

import pytest

os.environ.setdefault("SPOT_VAPOR_HEADLESS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

TESTS = Path(__file__).resolve().parent
sys.path.insert(0, str(TESTS))          # for ``import support``


def pytest_ignore_collect(collection_path, config):
    """With ``-m "not slow"`` every integration test would be deselected: do not import those modules at all (they
    load torch, PyBullet and gRPC, which is most of a quick run's time)."""
    if config.option.markexpr.replace(" ", "") == "notslow":
        return (TESTS / "integration") in (collection_path.resolve(), *collection_path.resolve().parents) or None
    return None


def pytest_collection_modifyitems(config, items):
    integration = TESTS / "integration"
    for item in items:
        if integration in Path(item.fspath).resolve().parents:
            item.add_marker(pytest.mark.slow)
