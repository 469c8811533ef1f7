"""UDP listener for VLP-16 data packets: assembles sweeps in a background thread.

``Vlp16Receiver(port, host="127.0.0.1")`` binds a UDP socket and decodes every packet (spot_vapor.driver.vlp16). A
sweep ends when the azimuth wraps (a new revolution starts) or when no packet arrived for ``idle_flush_s`` (a
sender that bursts one revolution at a time). ``latest()`` returns the newest complete sweep as
``(points (N, 4) float32 sensor frame, local receive time s, azimuth step deg or None)`` or None (the step:
``vlp16.azimuth_step_deg``, which perception needs to scale the intensity sums). ``packets_received`` counts valid
packets, ``bad_packets`` counts datagrams that were not VLP-16 data packets (ignored, e.g. position packets on port
8308 never arrive here, but a misdirected sender might, or a sensor of another model). The first datagram ignored
for each reason is logged as a warning, with the reason (vlp16.PacketError's message).

Sweep time is the local wall-clock time (time.time()) at which the sweep's last packet arrived: the HAL works in
local time and the packets' own microseconds-past-the-hour carry no date.
"""

from __future__ import annotations

import logging
import socket
import threading
import time

import numpy as np

from spot_vapor.driver import vlp16

log = logging.getLogger(__name__)


class Vlp16Receiver:
    def __init__(self, port: int = vlp16.DEFAULT_PORT, host: str = "127.0.0.1", idle_flush_s: float = 0.03):
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            self._sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 * 1024 * 1024)
        except OSError:
            pass
        self._sock.bind((host, port))
        self._sock.settimeout(0.01)  # also the idle-flush check period
        self.port = self._sock.getsockname()[1]
        self._idle_flush_s = idle_flush_s
        self._lock = threading.Lock()
        self._latest: tuple[np.ndarray, float, float | None] | None = None
        self._pending: list[bytes] = []   # raw packets of the sweep being assembled
        self._last_azimuth: int | None = None
        self._sweep_first_azimuth: int | None = None
        self._last_packet_time = 0.0
        self.packets_received = 0
        self.bad_packets = 0
        self._reasons_logged: set[str] = set()
        self.sweeps = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="vlp16-receiver", daemon=True)
        self._thread.start()

    def latest(self) -> tuple[np.ndarray, float, float | None] | None:
        with self._lock:
            return self._latest

    def _flush(self, when: float) -> None:
        if self._pending:
            points, step = vlp16.decode_sweep(self._pending)   # one vectorised decode per sweep
            with self._lock:
                self._latest = (points, when, step)
                self.sweeps += 1
        self._pending = []

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._sock.recv(2048)
            except socket.timeout:
                if self._pending and time.time() - self._last_packet_time > self._idle_flush_s:
                    self._flush(self._last_packet_time)
                    self._last_azimuth = None
                continue
            except OSError:
                break
            now = time.time()
            try:
                azimuth = vlp16.first_azimuth(data)
                vlp16.check_packet(data)
            except vlp16.PacketError as error:
                self.bad_packets += 1
                if str(error) not in self._reasons_logged:
                    self._reasons_logged.add(str(error))
                    log.warning("VLP-16 receiver on port %d: ignoring datagrams: %s", self.port, error)
                continue
            self.packets_received += 1
            if self._last_azimuth is not None and azimuth < self._last_azimuth:
                self._flush(self._last_packet_time)   # wrapped: the previous revolution is complete
                self._sweep_first_azimuth = None
            if self._sweep_first_azimuth is None:
                self._sweep_first_azimuth = azimuth
            self._pending.append(data)
            self._last_azimuth = azimuth
            self._last_packet_time = now
            # A revolution that already covers >= 359 deg is complete: hand it over now rather than at the wrap.
            last_block_azimuth = vlp16.last_azimuth(data)
            if (last_block_azimuth - self._sweep_first_azimuth) % 36000 >= 35900:
                self._flush(now)
                self._last_azimuth = self._sweep_first_azimuth = None

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=1.0)
        try:
            self._sock.close()
        except OSError:
            pass
