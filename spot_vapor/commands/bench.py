"""`spot-vapor bench AREA`: measure speed and print one JSON object.

Each area is a module spot_vapor/bench/<area>.py with ``run(quick: bool) -> dict``. Figures are medians over
repeats measured in the same run; ratios are computed from figures of the same run. Every result names the machine:
``cpu_count``, ``cpu_model`` and, for areas that use torch, ``cpu_capability`` (AVX2, AVX512: the same code runs at
quite different speeds on the two, docs/learning.md).
"""

from __future__ import annotations

import importlib
import json
import os
import platform
import sys

AREAS = ("sim", "lidar", "perception", "tick", "train", "emulator")


def add_arguments(parser):
    parser.add_argument("area", choices=AREAS, help="what to measure")
    parser.add_argument("--quick", action="store_true", help="fewer repeats (a smoke test, noisier figures)")


def cpu_model() -> str:
    """The CPU's model name (figures differ a lot between machine kinds: quote them with it)."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def main(args) -> int:
    module = importlib.import_module(f"spot_vapor.bench.{args.area}")
    result = module.run(quick=args.quick)
    result.setdefault("area", args.area)
    result.setdefault("cpu_count", os.cpu_count())
    result.setdefault("cpu_model", cpu_model())
    torch = sys.modules.get("torch")           # an area that imported it: the vector width its kernels use
    if torch is not None:
        result.setdefault("cpu_capability", torch.backends.cpu.get_cpu_capability())
    print(json.dumps(result, indent=2, sort_keys=True))
    return 0
