"""`spot-vapor import-bag BAG... --out DIR`: ROS 1 (.bag) and ROS 2 (sqlite3, MCAP) bags of a Spot's driving ->
raw logs that `spot-vapor dataset` reads like any other.

One log per bag, ``DIR/<bag name>.vlog``, written atomically. Topics are spot_ros's / spot_ros2's and the velodyne
driver's unless ``--topic ROLE=NAME`` names another (datasets/bag_import.py lists the roles and defaults). Progress
and anything odd about a bag (cut, ticks left out) go to stderr; a JSON summary to stdout.
"""

from __future__ import annotations

import json
import sys


def add_arguments(parser):
    from spot_vapor.datasets.bag_import import ROLES
    from spot_vapor.datasets.ros_messages import TWIST_FRAMES

    parser.add_argument("bags", nargs="+", metavar="BAG",
                        help="a ROS 1 .bag file, a ROS 2 bag folder, or a ROS 2 .db3 / .mcap file")
    parser.add_argument("--out", required=True, metavar="DIR", help="directory for the raw logs")
    parser.add_argument("--topic", action="append", default=[], metavar="ROLE=NAME",
                        help=f"the bag's topic for a role (repeatable); roles: {', '.join(ROLES)}")
    parser.add_argument("--lidar-mount", type=float, nargs=6, default=None,
                        metavar=("X", "Y", "Z", "ROLL", "PITCH", "YAW"),
                        help="the LiDAR's pose in the body frame (m, rad), instead of the bag's /tf and /tf_static")
    parser.add_argument("--body-frame", default=None, metavar="FRAME",
                        help="tf frame of Spot's body (default: body, or the one <namespace>/body)")
    parser.add_argument("--odom-twist-frame", choices=TWIST_FRAMES, default="odom",
                        help="frame of the odometry's twist: odom (spot_ros and spot_ros2: the default) or body "
                             "(the ROS convention)")
    parser.add_argument("--rate-hz", type=float, default=None,
                        help="control ticks per second at most (default: the configuration's control.rate_hz)")
    parser.add_argument("--azimuth-step", type=float, default=None, metavar="DEG",
                        help="the LiDAR's angle between a ring's firings, for eq.-4 'sum' maps (default: unknown)")
    parser.add_argument("--config", default=None, help="configuration YAML (default configs/default.yaml)")


def main(args) -> int:
    from spot_vapor.config import load_config
    from spot_vapor.datasets.bag_import import ImportOptions, check_topic_flags, import_bags
    from spot_vapor.core.validation import check_flags, positive, within

    check_flags(args, within(args, 0.5, 50, "rate_hz") + positive(args, "azimuth_step"))
    options = ImportOptions(topics=check_topic_flags(args.topic),
                            lidar_mount=tuple(args.lidar_mount) if args.lidar_mount else None,
                            body_frame=args.body_frame, twist_frame=args.odom_twist_frame, rate_hz=args.rate_hz,
                            azimuth_step_deg=args.azimuth_step)
    config = load_config(args.config)
    results = import_bags(args.bags, args.out, config, options, progress=_stderr)
    print(json.dumps({"out": args.out, "logs": [vars(r) for r in results]}, indent=2, sort_keys=True))
    return 0


def _stderr(message: str) -> None:
    print(message, file=sys.stderr, flush=True)
