"""Settings of the Spot SDK backend (section ``real`` once the lead wires it into Config; defaults otherwise).

All times in seconds, velocities in m/s and rad/s. ``SpotBackend(config, ...)`` reads ``config.real`` when the
composed Config has one, else these defaults; ``SPOT_VAPOR_VELODYNE_PORT`` overrides ``velodyne_port`` (tests run the
emulator's VLP-16 stream on a free port).
"""

from __future__ import annotations

from dataclasses import dataclass

from spot_vapor.core.validation import positive


@dataclass
class SpotBackendConfig:
    client_name: str = "spot-vapor"
    rpc_timeout_s: float = 1.0          # every RPC the backend makes; a robot that does not answer in time is lost
    time_sync_timeout_s: float = 5.0
    estop_timeout_s: float = 9.0        # --software-estop endpoint: motors cut after this long without check-in
    max_command_duration_s: float = 0.6  # the robot stops by itself this long after the last command at most
    max_vx: float = 1.0
    max_vy: float = 0.6
    max_wz: float = 1.2
    velodyne_port: int = 2368
    velodyne_bind: str = ""             # "" -> 127.0.0.1 for a loopback robot (the emulator), 0.0.0.0 otherwise
    scan_wait_s: float = 2.0            # no VLP-16 packet this long after connect -> point-cloud service fallback
    stale_scan_s: float = 1.5           # newest scan older than this -> stop and raise
    lidar_mount_z_m: float = 0.20       # body_tform_sensor when the robot does not report one
    point_cloud_source: str = "velodyne-point-cloud"

    def validate(self):
        problems = positive(self, "rpc_timeout_s", "time_sync_timeout_s", "estop_timeout_s", "max_command_duration_s",
                            "max_vx", "max_vy", "max_wz", "scan_wait_s", "stale_scan_s")
        if not 0 < self.max_command_duration_s <= 1.0:
            problems.append(("max_command_duration_s", "must be within (0, 1] s so a dead controller stops the robot"))
        if not 0 <= self.velodyne_port <= 65535:
            problems.append(("velodyne_port", "must be a UDP port 0..65535"))
        return problems
