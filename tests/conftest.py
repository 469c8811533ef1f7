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


def pytest_collection_modifyitems(config, items):
    integration = TESTS / "integration"
    for item in items:
        if integration in Path(item.fspath).resolve().parents:
            item.add_marker(pytest.mark.slow)
