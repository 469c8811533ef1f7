"""`spot-vapor bench emulator`: client-side latency through the Spot API emulator and the control loop's rate.

The emulator runs as its own process (`spot-vapor emulate --world open`, PyBullet, real time), the client here uses
the real SpotBackend over the unmodified bosdyn-client, so the figures include TLS, gRPC and protobuf on both sides.

Keys (medians over repeats of the same run):
    state_ms        SpotBackend.read_state() (GetRobotState + conversion)
    command_ms      SpotBackend.send_velocity() (RobotCommand with a time-synced end time)
    scan_ms         a full 16 x 900 sweep through the point-cloud service (GetPointCloud + conversion)
    vlp16_age_ms    age of the newest VLP-16 sweep when read_scan() returns it (UDP path, includes the 10 Hz period)
    loop_hz         achieved tick rate of run_trial (dwa) at control.rate_hz = 20 against the emulator
    loop_tick_ms    median tick compute time in that run
    vlp16_encode_ms, vlp16_decode_ms   one 16 x 900 sweep through driver/vlp16.py (emulator / backend side)
    lidar_hz        distinct VLP-16 sweeps per second seen by read_scan() over 2 s
    image_ms        {source: GetImage latency} for every image source, one source a call (default format: JPEG
                    for the fisheye images, RAW depth), rendered in the emulator's render process
    image_size      the emulator's rendered image size (cols x rows)
    loop_hz_images, loop_tick_ms_images, lidar_hz_images   the same loop and LiDAR rate while another client
                    pulls images at IMAGE_PULL_HZ, cycling through the sources; image_pull_hz is the rate it got
"""

from __future__ import annotations

import os
import re
import socket
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

PASSWORD = "bench-password"
IMAGE_PULL_HZ = 5.0


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _median_ms(fn, n: int) -> float:
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t) * 1e3)
    return float(np.median(times))


def _lidar_hz(backend, seconds: float = 2.0) -> float:
    """Distinct VLP-16 sweeps per second that read_scan() returns, polled every 20 ms."""
    times = set()
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        scan = backend.read_scan()
        if scan is not None and scan.source == "vlp16-udp":
            times.add(scan.time_s)
        time.sleep(0.02)
    return len(times) / seconds


class _ImagePuller(threading.Thread):
    """Pulls one image at a time at ``rate_hz`` through its own SDK client, cycling through ``sources``."""

    def __init__(self, image_client, sources, rate_hz: float):
        super().__init__(name="bench-image-puller", daemon=True)
        self.client, self.sources, self.period = image_client, list(sources), 1.0 / rate_hz
        self.done = threading.Event()
        self.count, self.started = 0, None

    def run(self):
        self.started = time.monotonic()
        next_at = self.started
        while not self.done.is_set():
            self.client.get_image_from_sources([self.sources[self.count % len(self.sources)]])
            self.count += 1
            next_at += self.period
            self.done.wait(max(0.0, next_at - time.monotonic()))

    def rate(self) -> float:
        return self.count / (time.monotonic() - self.started) if self.started else 0.0


def _loop(backend, config, quick: bool, prefix: str, result: dict) -> None:
    from spot_vapor.control.loop import run_trial
    from spot_vapor.control.scorers import make_scorer

    trial = run_trial(backend, (3.0 if quick else 6.0, 0.0), make_scorer("dwa", config, None), config,
                      stand=False, handle_signals=False, plot=False)
    result[f"loop_hz{prefix}"] = trial.ticks / trial.time_s if trial.time_s and trial.time_s > 0 else None
    result[f"loop_tick_ms{prefix}"] = float(np.median(trial.tick_ms)) if trial.tick_ms else None
    result[f"loop_outcome{prefix}"] = trial.outcome


def run(quick: bool = False) -> dict:
    import bosdyn.client

    from spot_vapor.config import load_config
    from spot_vapor.driver.spot_backend import SpotBackend
    from spot_vapor.config.spot import SpotBackendConfig

    repeats = 15 if quick else 60
    from spot_vapor.driver import vlp16

    rng = np.random.default_rng(0)
    az, el = np.meshgrid(np.arange(900) * 2 * np.pi / 900, np.radians(np.arange(-15, 16, 2)), indexing="ij")
    r = rng.uniform(0.5, 60.0, az.shape)
    sweep = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el),
                      rng.uniform(0, 255, az.shape)], -1).reshape(-1, 4)
    packets = vlp16.encode_sweep(sweep)
    codec = {"vlp16_encode_ms": _median_ms(lambda: vlp16.encode_sweep(sweep), repeats),
             "vlp16_decode_ms": _median_ms(lambda: vlp16.decode_packets(packets), repeats),
             "vlp16_packets_per_sweep": len(packets)}
    vport = _free_udp_port()
    ca = os.path.join(tempfile.mkdtemp(prefix="spot-vapor-bench-"), "ca.pem")
    env = dict(os.environ, BOSDYN_CLIENT_USERNAME="bench", BOSDYN_CLIENT_PASSWORD=PASSWORD)
    emu = subprocess.Popen([sys.executable, "-m", "spot_vapor", "emulate", "--world", "open", "--port", "0",
                            "--velodyne-port", str(vport), "--ca-out", ca],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    old_env = {k: os.environ.get(k) for k in ("BOSDYN_CLIENT_USERNAME", "BOSDYN_CLIENT_PASSWORD")}
    try:
        port = None
        deadline = time.time() + 120
        while time.time() < deadline and port is None:
            line = emu.stdout.readline()
            if not line:
                break
            m = re.match(r"emulator ready: address \S+ port (\d+)", line)
            port = int(m.group(1)) if m else None
        if port is None:
            raise RuntimeError("the emulator did not start")
        os.environ.update(BOSDYN_CLIENT_USERNAME="bench", BOSDYN_CLIENT_PASSWORD=PASSWORD)
        # The backend takes its real-robot settings from the config when it has them: the UDP port goes there.
        config = load_config(overrides={"control.rate_hz": 20.0, "real.velodyne_port": vport})
        real = SpotBackendConfig(velodyne_port=vport)
        result: dict = {"repeats": repeats, **codec}
        with SpotBackend(config, "127.0.0.1", port=port, ca_path=ca, software_estop=True, real=real,
                         log=lambda s: None) as backend:
            backend.stand()
            result["state_ms"] = _median_ms(backend.read_state, repeats)
            result["command_ms"] = _median_ms(lambda: backend.send_velocity(0.0, 0.0, 0.0, 0.5), repeats)
            result["scan_ms"] = _median_ms(backend._service_scan, max(5, repeats // 3))
            ages = []
            for _ in range(repeats):
                scan = backend.read_scan()
                if scan is not None and scan.source == "vlp16-udp":
                    ages.append((time.time() - scan.time_s) * 1e3)
                time.sleep(0.02)
            result["vlp16_age_ms"] = float(np.median(ages)) if ages else None
            result["lidar_hz"] = _lidar_hz(backend)
            _loop(backend, config, quick, "", result)
            result["loop_rate_target_hz"] = 20.0
            # Images through a client of their own (another program on the robot's network, as a viewer would be).
            sdk = bosdyn.client.create_standard_sdk("spot-vapor-bench-images", cert_resource_glob=ca)
            viewer = sdk.create_robot("127.0.0.1")
            viewer.update_secure_channel_port(port)
            viewer.authenticate("bench", PASSWORD, timeout=5)
            images = viewer.ensure_client("image")
            sources = [src.name for src in images.list_image_sources()]
            first = images.get_image_from_sources([sources[0]])[0].shot.image   # waits for the render process
            result["image_size"] = f"{first.cols}x{first.rows}"
            per_source: dict[str, list[float]] = {name: [] for name in sources}
            for _ in range(3 if quick else 8):
                for name in sources:
                    t = time.perf_counter()
                    images.get_image_from_sources([name])
                    per_source[name].append((time.perf_counter() - t) * 1e3)
            result["image_ms"] = {name: float(np.median(v)) for name, v in per_source.items()}
            puller = _ImagePuller(images, sources, IMAGE_PULL_HZ)
            puller.start()
            try:
                result["lidar_hz_images"] = _lidar_hz(backend)
                _loop(backend, config, quick, "_images", result)
            finally:
                puller.done.set()
                puller.join(timeout=10)
            result["image_pull_hz"] = puller.rate()
            result["image_pull_target_hz"] = IMAGE_PULL_HZ
        return result
    finally:
        for k, v in old_env.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
        emu.terminate()
        try:
            emu.wait(timeout=20)
        except subprocess.TimeoutExpired:
            emu.kill()
            emu.wait()
