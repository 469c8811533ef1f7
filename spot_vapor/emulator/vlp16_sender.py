"""Streams the simulated LiDAR as VLP-16 data packets over UDP to 127.0.0.1:<port> (default 2368).

Each new sweep of the simulator (EmulatedRobot.last_scan, body frame) is moved into the sensor frame (a level mount
``mount_z_m`` above the body centre) and encoded with spot_vapor.driver.vlp16, the module the backend decodes with.
One revolution is sent as a burst of packets, revolutions at the LiDAR rate. With the "stale-scan" fault nothing new
is sent (a frozen sensor).
"""

from __future__ import annotations

import socket
import threading
import time

import numpy as np

from spot_vapor.driver import vlp16


class Vlp16Sender:
    def __init__(self, robot, port: int, mount_z_m: float, host: str = "127.0.0.1", poll_s: float = 0.01):
        self.robot, self.port, self.host = robot, port, host
        self.mount_z_m = mount_z_m
        self.poll_s = poll_s
        self.sweeps_sent = 0
        self.packets_sent = 0
        self.last_sent = None             # the Scan (body frame) of the last sweep sent, for tests
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="vlp16-sender", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _run(self) -> None:
        last_sent = None
        while not self._stop.wait(self.poll_s):
            robot = self.robot
            with robot.lock:
                scan, frozen, dropped = robot.last_scan, robot.scan_frozen, robot.dropped
            if scan is None or frozen or dropped or scan is last_sent:
                continue
            last_sent = self.last_sent = scan
            points = scan.points.astype(np.float64).copy()
            points[:, 2] -= self.mount_z_m
            now = time.time()
            micros = int((now % 3600.0) * 1e6)
            for packet in vlp16.encode_sweep(points, micros):
                try:
                    self._sock.sendto(packet, (self.host, self.port))
                except OSError:
                    break  # nobody listening is fine for UDP; a real error ends this sweep only
                self.packets_sent += 1
            self.sweeps_sent += 1

    def close(self) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout=2.0)
        self._sock.close()
