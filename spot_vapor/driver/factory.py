"""Backend factory for the CLI: ``--backend sim|real`` -> a Backend (not yet connected; use it as ``with backend:``).

- sim: ``SimBackend(world, config.sim, seed, gui)`` on the world from ``--world`` (default: the bundled "demo").
- real: ``spot_vapor.driver.spot_backend.SpotBackend(config, hostname=, port=, ca_path=, software_estop=)``, imported
  only when asked for (it pulls in bosdyn-client). Credentials are the SpotBackend's business (environment), never
  command-line flags.
"""

from __future__ import annotations

import argparse

from spot_vapor.core.types import BackendError

BACKENDS = ("sim", "real")
DEFAULT_WORLD = "demo"


def add_backend_arguments(parser: argparse.ArgumentParser) -> None:
    """The flags every command that drives a robot shares."""
    parser.add_argument("--backend", choices=BACKENDS, default="sim", help="sim (PyBullet) or real (Spot SDK)")
    parser.add_argument("--world", default=None,
                        help=f"world file or bundled world name (sim; default {DEFAULT_WORLD!r}); with --backend "
                             "real it only draws the map under the trajectory plot")
    parser.add_argument("--seed", type=int, default=None, help="seed for the simulator (default: config seed)")
    parser.add_argument("--gui", action="store_true", help="show the PyBullet GUI (sim)")
    parser.add_argument("--hostname", default=None, help="robot address (real), e.g. 192.168.80.3 or 127.0.0.1")
    parser.add_argument("--port", type=int, default=None, help="robot API port (real; emulator: its port)")
    parser.add_argument("--ca", default=None, help="CA certificate for the robot's TLS (real; emulator: its CA)")
    parser.add_argument("--software-estop", action="store_true",
                        help="(real) register a software E-Stop endpoint (only where no operator E-Stop runs)")


def check_backend_arguments(args) -> None:
    """Range checks of the shared flags: ConfigError naming the flag (``error: --seed: ...``, exit 2)."""
    from spot_vapor.core.validation import check_flags, seeds, within

    check_flags(args, seeds(args, "seed") + within(args, 1, 65535, "port"))


def load_world_from_args(args, default: str | None = DEFAULT_WORLD):
    """The World named by ``args.world`` (or ``default``; None -> no world)."""
    from spot_vapor.sim.world import load_world, resolve_world

    name = getattr(args, "world", None) or default
    if name is None:
        return None
    return load_world(resolve_world(name))


def make_backend(args, config, world=None):
    """Build the backend ``args.backend`` asks for. ``world`` (sim) defaults to ``load_world_from_args(args)``."""
    kind = getattr(args, "backend", "sim")
    seed = args.seed if getattr(args, "seed", None) is not None else config.seed
    if kind == "sim":
        from spot_vapor.driver.sim_backend import SimBackend

        if world is None:
            world = load_world_from_args(args)
        return SimBackend(world, config.sim, seed=seed, gui=bool(getattr(args, "gui", False)))
    if kind == "real":
        if not getattr(args, "hostname", None):
            raise BackendError("--backend real needs --hostname (the robot's address, or 127.0.0.1 for the emulator)")
        try:
            from spot_vapor.driver.spot_backend import SpotBackend
        except ModuleNotFoundError as exc:
            raise BackendError(f"the real-robot backend is not available: {exc}") from None
        return SpotBackend(config, hostname=args.hostname, port=getattr(args, "port", None),
                           ca_path=getattr(args, "ca", None),
                           software_estop=bool(getattr(args, "software_estop", False)))
    raise BackendError(f"unknown backend {kind!r} (expected one of {', '.join(BACKENDS)})")
