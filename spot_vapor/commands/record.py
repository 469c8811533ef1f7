"""`spot-vapor record --backend real --out DIR`: raw logs from a real Spot while an operator drives it (tablet).

Takes NO lease, registers no E-Stop and sends no command: it only logs in, time-syncs and reads the robot state and
the LiDAR (VLP-16 packets, else the point-cloud service) at ``--rate-hz``. Writes one `spot-vapor-rawlog/1` file
(datasets/rawlog.py) per recording: ``DIR/real-<UTC time>.vlog`` with state, cost maps of the latest scan (perception's
compute_cost_maps, the live loop's code) and the commanded velocity as NaN (the tablet's commands are not visible
through the API). Ends with Ctrl-C / SIGTERM or after ``--duration``; the log then gets its footer. A lost connection
also ends the recording with a footer that carries the error (the data up to there is good).

Credentials: BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD or a prompt, as for `spot-vapor run`.
"""

from __future__ import annotations

import dataclasses
import signal
import sys
import threading
import time
from pathlib import Path


def add_arguments(parser):
    parser.add_argument("--backend", choices=("real",), default="real",
                        help="only real: simulated driving data comes from `spot-vapor collect`")
    parser.add_argument("--hostname", required=True, help="robot address (127.0.0.1 for the emulator)")
    parser.add_argument("--port", type=int, default=None, help="robot API port (emulator: its port)")
    parser.add_argument("--ca", default=None, help="CA certificate for the robot's TLS (emulator: its CA)")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory for the raw log")
    parser.add_argument("--rate-hz", type=float, default=10.0, help="ticks per second (default 10)")
    parser.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds of recording, counted from the first tick")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")


def main(args) -> int:
    from spot_vapor.config import load_config, to_dict
    from spot_vapor.driver.spot_backend import SpotBackend
    from spot_vapor.core.types import BackendError
    from spot_vapor.datasets.rawlog import RawLogWriter, tick_from_scan
    from spot_vapor.perception.costmaps import scan_cost_maps
    from spot_vapor.core.validation import check_flags, positive, within

    check_flags(args, within(args, 0.5, 50, "rate_hz") + within(args, 1, 65535, "port") + positive(args, "duration"))
    config = load_config(args.config)
    out = Path(args.out)
    path = out / time.strftime("real-%Y%m%d-%H%M%S.vlog", time.gmtime())
    done = threading.Event()
    previous = {s: signal.signal(s, lambda *_: done.set()) for s in (signal.SIGINT, signal.SIGTERM)}
    writer = None
    error = None
    backend = SpotBackend(config, hostname=args.hostname, port=args.port, ca_path=args.ca, take_control=False)
    try:
        with backend:
            writer = RawLogWriter(path, source="real", config=to_dict(config), perception=to_dict(config.perception),
                                  info={"hostname": args.hostname, "rate_hz": args.rate_hz,
                                        "command": "unknown (operator drives with the tablet)"})
            print(f"recording to {path} (Ctrl-C to stop)", file=sys.stderr, flush=True)
            period = 1.0 / args.rate_hz
            scan_cost_maps(None, config.perception)     # import and compile the cost maps now, not in a tick
            deadline = None          # --duration counts from the first tick: the first scan's maps may compile
            next_t = time.monotonic()
            maps_tick, maps_scan_time = None, None
            while not done.is_set() and (deadline is None or time.monotonic() < deadline):
                try:
                    state = backend.read_state()
                    scan = backend.read_scan()
                except BackendError as exc:
                    error = str(exc)
                    break
                if scan is not None and scan.time_s != maps_scan_time:
                    maps_tick, maps_scan_time = tick_from_scan(state, None, scan, config.perception), scan.time_s
                tick = (tick_from_scan(state, None, None, config.perception) if maps_tick is None
                        else dataclasses.replace(maps_tick, state=state))
                writer.append(tick)
                if deadline is None and args.duration is not None:
                    deadline = time.monotonic() + args.duration
                    next_t = time.monotonic()
                next_t += period
                delay = next_t - time.monotonic()
                if delay > 0:
                    done.wait(delay)
                else:
                    next_t = time.monotonic()
    finally:
        if writer is not None:
            writer.close({"ended": "error" if error else "operator", "error": error})
        for s, handler in previous.items():
            signal.signal(s, handler)
    if writer is not None:
        print(f"recorded {writer.ticks} ticks to {path}", file=sys.stderr)
    if error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    return 0
