"""`spot-vapor drive`: stand at the world's start, hold one body-velocity command, summarise what happened.

The command is first clamped to the backend's velocity limits (``velocity_limits``: what the robot would do with
it anyway), reported as sent, next to the request when they differ. It is re-sent every 0.1 s with a 0.5 s
duration, as the control loop sends its commands, so the robot's own expiry semantics are exercised. Entrapment
uses the shared definition (control/outcome.EntrapmentDetector: net motion over the window against the command
sent), as the control loop and the evaluation do.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

RESEND_PERIOD_S = 0.1
COMMAND_DURATION_S = 0.5


def add_arguments(parser) -> None:
    from spot_vapor.driver.factory import add_backend_arguments

    add_backend_arguments(parser)   # --backend sim|real, --world, --seed, --gui, --hostname, ...
    parser.add_argument("--velocity", nargs=3, type=float, metavar=("VX", "VY", "WZ"), required=True,
                        help="body-frame command: m/s, m/s, rad/s")
    parser.add_argument("--duration", type=float, required=True, metavar="S", help="how long to hold it (s)")
    parser.add_argument("--config", default=None, help="configuration YAML (default: configs/default.yaml)")
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of a text summary")


def drive(backend, velocity: tuple[float, float, float], duration_s: float, entrapment_window_s: float = 2.0) -> dict:
    """Hold ``velocity`` on a connected ``backend`` for ``duration_s``; return the summary (see module doc).
    ``entrapment_window_s``: the loop's ``control.entrapment_window_s`` (main passes the configuration's)."""
    from spot_vapor.control.outcome import EntrapmentDetector, path_length

    requested = tuple(float(v) for v in velocity)
    vx, vy, wz = (max(-m, min(m, v)) for v, m in zip(requested, backend.velocity_limits))
    backend.stand()
    detector = EntrapmentDetector(window_s=entrapment_window_s)
    start = backend.now()
    first = backend.read_state()
    samples = [(first.time_s, first.x, first.y, first.yaw)]
    currents, loads = [first.battery_current_a], [first.joint_load]
    unwrapped_yaw, last_yaw = first.yaw, first.yaw
    ticks = int(round(duration_s / RESEND_PERIOD_S))
    for _ in range(ticks):
        backend.send_velocity(vx, vy, wz, COMMAND_DURATION_S)
        backend.sleep(RESEND_PERIOD_S)
        st = backend.read_state()
        unwrapped_yaw += math.remainder(st.yaw - last_yaw, 2 * math.pi)
        last_yaw = st.yaw
        samples.append((st.time_s, st.x, st.y, unwrapped_yaw))
        currents.append(st.battery_current_a)
        loads.append(st.joint_load)
        detector.update(st.time_s, (vx, vy, wz), (st.x, st.y, st.yaw))
    backend.stop()
    final = backend.read_state()
    xy = np.array([(s[1], s[2]) for s in samples])
    load_std = np.std(np.array(loads), axis=0)
    collisions = dict(final.extras.get("collisions_total", {}))
    return {
        "final_pose": {"x": final.x, "y": final.y, "yaw": final.yaw},
        "distance_m": path_length(xy),
        "net_displacement_m": float(math.hypot(xy[-1, 0] - xy[0, 0], xy[-1, 1] - xy[0, 1])),
        "turned_rad": float(samples[-1][3] - samples[0][3]),
        "mean_current_a": float(np.mean(currents)),
        "peak_current_a": float(np.max(currents)),
        "collisions": collisions,
        "entrapped": bool(detector.entrapped),
        "joint_load_std": float(np.mean(load_std)),
        "joint_load_std_per_joint": [float(v) for v in load_std],
        "command": {"vx": vx, "vy": vy, "wz": wz},
        "requested": dict(zip(("vx", "vy", "wz"), requested)),
        "clamped": (vx, vy, wz) != requested,
        "duration_s": float(backend.now() - start),
    }


def main(args) -> int:
    from spot_vapor.config import load_config, to_dict
    from spot_vapor.driver.factory import check_backend_arguments, load_world_from_args, make_backend
    from spot_vapor.core.validation import check_flags, positive

    check_backend_arguments(args)
    check_flags(args, positive(args, "duration"))
    config = load_config(args.config)
    seed = config.seed if args.seed is None else args.seed
    world = load_world_from_args(args, default="demo" if args.backend == "sim" else None)
    wall0 = time.perf_counter()
    with make_backend(args, config, world) as backend:
        summary = drive(backend, tuple(args.velocity), args.duration, config.control.entrapment_window_s)
    wall = time.perf_counter() - wall0
    summary.update({"backend": args.backend, "world": world.name if world else None,
                    "world_file": world.source if world else None, "seed": seed, "wall_time_s": wall,
                    "real_time_factor": summary["duration_s"] / wall if wall > 0 else None,
                    "config": to_dict(config)})
    if args.json:
        print(json.dumps(summary, sort_keys=True))
        return 0
    pose = summary["final_pose"]
    where = f"world {world.name} ({world.source})" if world else f"backend {args.backend}"
    cmd, asked = summary["command"], summary["requested"]
    print(f"{where}, seed {seed}, command vx={cmd['vx']:g} m/s "
          f"vy={cmd['vy']:g} m/s wz={cmd['wz']:g} rad/s for {args.duration:g} s")
    if summary["clamped"]:
        print(f"                 (asked vx={asked['vx']:g} vy={asked['vy']:g} wz={asked['wz']:g}: clamped to the "
              f"backend's limits)")
    print(f"final pose       x={pose['x']:.2f} m  y={pose['y']:.2f} m  yaw={pose['yaw']:.2f} rad")
    print(f"distance         {summary['distance_m']:.2f} m travelled, {summary['net_displacement_m']:.2f} m net, "
          f"turned {summary['turned_rad']:.2f} rad")
    print(f"battery current  mean {summary['mean_current_a']:.2f} A, peak {summary['peak_current_a']:.2f} A")
    collisions = ", ".join(f"{k}: {v}" for k, v in sorted(summary["collisions"].items())) or "none"
    print(f"collisions       {collisions}")
    print(f"entrapped        {'yes' if summary['entrapped'] else 'no'}")
    print(f"joint load std   {summary['joint_load_std']:.2f} N·m (mean over the 12 joints)")
    print(f"{summary['duration_s']:.1f} s of robot time in {wall:.1f} s wall "
          f"({summary['real_time_factor']:.1f}x real time)")
    return 0
