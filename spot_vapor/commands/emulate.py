"""`spot-vapor emulate`: serve the Spot API on 127.0.0.1, backed by the PyBullet simulator.

Prints one ready line when it serves (tests parse it):
    emulator ready: address 127.0.0.1 port 45123 ca /tmp/spot-vapor-emulator-45123-ca.pem velodyne-port 2368 \
        data-buffer /tmp/spot-vapor-emulator-45123-data-buffer.jsonl
then one line per robot event (login, lease, power, stand, sit, faults, E-Stop ...; never credentials). Runs until
Ctrl-C / SIGTERM, or ``--duration`` seconds. Credentials it accepts: its own BOSDYN_CLIENT_USERNAME /
BOSDYN_CLIENT_PASSWORD environment, default user / password.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
import time


def add_arguments(parser):
    parser.add_argument("--world", default="demo", help="world file or bundled world name (default demo)")
    parser.add_argument("--port", type=int, default=0, help="gRPC port on 127.0.0.1 (0: pick a free one)")
    parser.add_argument("--velodyne-port", type=int, default=2368,
                        help="UDP port on 127.0.0.1 the VLP-16 packets go to (default 2368; -1: no stream)")
    parser.add_argument("--ca-out", default=None, metavar="PATH",
                        help="write the CA certificate here (default: spot-vapor-emulator-<port>-ca.pem in the temp "
                             "directory)")
    parser.add_argument("--fault", action="append", default=[], metavar="KIND@T",
                        help="inject a fault T seconds after the motors were first powered on: lease-takeover, "
                             "estop, drop, stale-scan (repeatable)")
    parser.add_argument("--clock-offset", type=float, default=0.0, metavar="S",
                        help="robot clock minus host clock, seconds (the client must time-sync)")
    parser.add_argument("--external-estop", action="store_true",
                        help="emulate an operator E-Stop endpoint that is registered and released "
                             "(default: none, so clients need --software-estop)")
    parser.add_argument("--data-buffer-out", default=None, metavar="PATH",
                        help="append operator comments and text messages here (default: "
                             "spot-vapor-emulator-<port>-data-buffer.jsonl beside the CA file)")
    parser.add_argument("--image-size", default="160x120", metavar="WxH",
                        help="size of the rendered camera images (default 160x120; a render costs CPU time in "
                             "proportion: about 20 ms at 160x120, 60-100 ms at 320x240 on a 2-core machine)")
    parser.add_argument("--kinematic", action="store_true",
                        help="use the kinematic stand-in instead of PyBullet (fast; no world physics)")
    parser.add_argument("--seed", type=int, default=None, help="simulator seed (default: config seed)")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop serving after S seconds")


def main(args) -> int:
    from spot_vapor.config import load_config
    from spot_vapor.emulator.faults import FaultSpecError, parse_fault
    from spot_vapor.emulator.server import EmulatorOptions, EmulatorServer
    from spot_vapor.core.validation import check_flags, positive, seeds, within

    check_flags(args, within(args, 0, 65535, "port") + within(args, -1, 65535, "velodyne_port") +
                positive(args, "duration") + seeds(args, "seed"))

    try:
        faults = tuple(parse_fault(f) for f in args.fault)
    except FaultSpecError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        width, height = (int(v) for v in args.image_size.lower().split("x"))
        if not (16 <= width <= 1280 and 16 <= height <= 960):
            raise ValueError
    except ValueError:
        print(f"error: --image-size {args.image_size!r}: expected WxH, 16x16 to 1280x960", file=sys.stderr)
        return 2
    config = load_config(args.config)
    seed = args.seed if args.seed is not None else config.seed
    renderer = None
    if args.kinematic:
        from spot_vapor.emulator.standin import KinematicStandIn

        sim = KinematicStandIn(mount_z_m=config.sim.lidar.mount_z_m, stand_height_m=config.sim.drive.stand_height_m)
    else:
        from spot_vapor.driver.sim_backend import SimBackend
        from spot_vapor.sim.world import load_world, resolve_world

        from spot_vapor.emulator.renderer import RenderWorker

        world = load_world(resolve_world(args.world))
        sim = SimBackend(world, config.sim, seed=seed)
        renderer = RenderWorker(world, config.sim, seed)
    options = EmulatorOptions(
        port=args.port,
        velodyne_port=None if args.velodyne_port < 0 else args.velodyne_port,
        ca_out=args.ca_out,
        clock_offset_s=args.clock_offset,
        faults=faults,
        external_estop=args.external_estop,
        username=os.environ.get("BOSDYN_CLIENT_USERNAME", "user"),
        password=os.environ.get("BOSDYN_CLIENT_PASSWORD", "password"),
        lidar_mount_z_m=config.sim.lidar.mount_z_m,
        max_command_duration_s=config.sim.locomotion.max_command_duration_s,
        locomotion=config.sim.locomotion,
        data_buffer_out=args.data_buffer_out,
        image_size=(width, height),
        renderer=renderer,
    )

    def log(text: str) -> None:
        print(f"emulator: {text}", flush=True)

    server = EmulatorServer(sim, options, log=log)
    done = threading.Event()

    def on_signal(signum, frame):
        done.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        server.start()
        print(f"emulator ready: address 127.0.0.1 port {server.port} ca {server.ca_path} velodyne-port "
              f"{args.velodyne_port} data-buffer {server.data_buffer_path}", flush=True)
        deadline = None if args.duration is None else time.monotonic() + args.duration
        while not done.wait(0.2):
            if deadline is not None and time.monotonic() >= deadline:
                break
    finally:
        server.stop()
        for s, handler in previous.items():
            signal.signal(s, handler)
    print("emulator stopped", flush=True)
    return 0
