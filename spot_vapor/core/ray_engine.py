"""`--engine ray`: independent jobs (evaluation trials, collection runs) as Ray tasks, one CPU each.

Which Ray: ``--ray-address ADDR``, else the RAY_ADDRESS environment variable, else a Ray started here for this one
command: this machine's cores, bound to 127.0.0.1, without dashboard or usage statistics, shut down at the end.
A Ray this process has already connected to (``ray.init``) is used as it is.

A job is a module-level function and picklable arguments. The function runs on a worker, which imports spot_vapor
itself and builds what the job needs there: a trial or a collection run builds its own simulator (a physics client
never leaves its process). What a job returns comes back to this process, which writes every file.

Failures: an exception inside a job is that job's error (not retried: it would fail the same way). A job whose
worker dies (killed, out of memory, its node lost) runs once more; dying again, it is reported as failed. A job
running longer than ``timeout_s`` is cancelled and reported as failed. Ray is imported here only, only when asked.
"""

from __future__ import annotations

import importlib.util
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Callable, Iterator, Sequence

from spot_vapor.config import ConfigError

ENGINES = ("processes", "ray")
# Before Ray is imported, so that its processes take 127.0.0.1 as the node's address and bind there (it is the
# single-node setting Ray uses on macOS and Windows), and do not report usage statistics.
LOCAL_RAY_ENVIRONMENT = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_USAGE_STATS_ENABLED": "0"}


@dataclass
class TaskOutcome:
    """A finished job: its index among the jobs, and what it returned or why it failed (``error`` not None)."""

    index: int
    result: Any = None
    error: str | None = None


def add_engine_arguments(parser, job: str) -> None:
    """``--engine processes|ray`` and ``--ray-address`` (eval: a job is a trial; collect: a collection run)."""
    parser.add_argument("--engine", choices=ENGINES, default="processes",
                        help=f"where each {job} runs: local worker processes (default) or Ray tasks (pip install "
                             f"'spot-vapor[cluster]')")
    parser.add_argument("--ray-address", default=None, metavar="ADDR",
                        help="the Ray cluster for --engine ray (default: RAY_ADDRESS, else a local Ray)")


def check_engine_flags(args) -> None:
    """Before any work: ``--ray-address`` goes with ``--engine ray`` only, and ``--engine ray`` needs Ray installed
    (looked up, not imported)."""
    if getattr(args, "ray_address", None) and args.engine != "ray":
        raise ConfigError("--ray-address", "", "only with --engine ray")
    if args.engine == "ray" and importlib.util.find_spec("ray") is None:
        raise ConfigError("--engine", "ray", _NOT_INSTALLED)


_NOT_INSTALLED = "Ray is not installed: pip install 'spot-vapor[cluster]'"


def _import_ray(local: bool):
    if local and "ray" not in sys.modules:
        for name, value in LOCAL_RAY_ENVIRONMENT.items():
            os.environ.setdefault(name, value)
    try:
        import ray
    except ImportError:
        raise ConfigError("--engine", "ray", _NOT_INSTALLED) from None
    return ray


@contextmanager
def ray_session(address: str | None) -> Iterator[Any]:
    """The ray module, connected (see the module docstring); a Ray started here is shut down on leaving."""
    address = address or os.environ.get("RAY_ADDRESS") or None
    ray = _import_ray(local=address is None)
    if ray.is_initialized():
        yield ray
        return
    try:
        if address is None:
            ray.init(address="local", include_dashboard=False, _node_ip_address="127.0.0.1", num_gpus=0)
        else:
            ray.init(address=address)
    except Exception as exc:  # noqa: BLE001 — Ray's start-up and connection failures are of many types
        ray.shutdown()
        raise ConfigError("--ray-address" if address else "--engine", address or "ray",
                          f"cannot start or reach Ray ({type(exc).__name__}: {_first_line(exc)})") from None
    try:
        yield ray
    finally:
        ray.shutdown()


def run_tasks(function: Callable, jobs: Sequence[tuple], *, address: str | None = None,
              max_in_flight: int | None = None, timeout_s: float | None = None,
              describe: Callable[[int], str] = str, progress: Callable[[str], None] | None = None
              ) -> Iterator[TaskOutcome]:
    """Run ``function(*jobs[i])`` for every i as Ray tasks of one CPU, at most ``max_in_flight`` at a time (None: the
    cluster's CPUs); yield each TaskOutcome as it finishes. ``describe(i)`` names job i in messages. No jobs: no Ray
    is started or reached."""
    if not jobs:
        return
    say = progress or (lambda message: None)
    with ray_session(address) as ray:
        from ray.exceptions import NodeDiedError, ObjectLostError, OutOfMemoryError, RayTaskError, WorkerCrashedError

        died = (WorkerCrashedError, NodeDiedError, OutOfMemoryError, ObjectLostError)
        task = ray.remote(num_cpus=1, max_retries=0)(function)
        limit = max(1, max_in_flight or int(ray.cluster_resources().get("CPU", 1)))
        pending = list(range(len(jobs)))
        attempts = [0] * len(jobs)
        in_flight: dict[Any, tuple[int, float]] = {}   # object ref -> (job index, submitted at)
        try:
            while pending or in_flight:
                while pending and len(in_flight) < limit:
                    i = pending.pop(0)
                    attempts[i] += 1
                    in_flight[task.remote(*jobs[i])] = (i, time.monotonic())
                ready, _ = ray.wait(list(in_flight), num_returns=1, timeout=1.0)
                for ref in ready:
                    i, _ = in_flight.pop(ref)
                    try:
                        yield TaskOutcome(i, result=ray.get(ref))
                    except RayTaskError as exc:
                        yield TaskOutcome(i, error=f"{type(exc.cause).__name__}: {exc.cause}")
                    except died as exc:
                        if attempts[i] < 2:
                            say(f"{describe(i)}: its Ray worker died ({type(exc).__name__}); running it once more")
                            pending.insert(0, i)
                        else:
                            yield TaskOutcome(i, error=f"its Ray worker died twice ({type(exc).__name__}: "
                                                       f"{_first_line(exc)})")
                    except ray.exceptions.RayError as exc:
                        yield TaskOutcome(i, error=f"{type(exc).__name__}: {_first_line(exc)}")
                if timeout_s is not None:
                    now = time.monotonic()
                    for ref, (i, submitted) in list(in_flight.items()):
                        if now - submitted > timeout_s:
                            ray.cancel(ref, force=True)
                            del in_flight[ref]
                            yield TaskOutcome(i, error=f"exceeded {timeout_s:.0f} s of wall time")
        finally:
            for ref in in_flight:
                ray.cancel(ref, force=True)


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
