"""The real-robot backend (SpotBackend over the unmodified bosdyn-client) against the Spot API emulator.

End to end: `spot-vapor run --backend real` against `spot-vapor emulate` reaches a world's goal. Faults make the
controller stop the robot (no command outlives its duration) and exit non-zero with a clear message. Clock offsets
change nothing; an E-Stop-less robot is refused; credentials never appear in output, logs or arguments; close() runs
stop, sit, safe power off, lease return, E-Stop end, time-sync stop in that order.
"""

import json
import logging
import os
import re
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from spot_vapor.driver.spot_backend import SpotBackend
from spot_vapor.config.spot import SpotBackendConfig
from spot_vapor.core.types import BackendError
from spot_vapor.emulator.faults import parse_fault
from spot_vapor.emulator.server import EmulatorOptions, EmulatorServer
from spot_vapor.emulator.standin import KinematicStandIn

PASSWORD = "Zebra-7781-unique-secret"
MAX_DURATION_S = SpotBackendConfig().max_command_duration_s


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def client_env(velodyne_port, password=PASSWORD):
    env = dict(os.environ, BOSDYN_CLIENT_USERNAME="operator", BOSDYN_CLIENT_PASSWORD=password,
               SPOT_VAPOR_VELODYNE_PORT=str(velodyne_port))
    return env


@pytest.fixture
def emulator():
    servers = []

    def start(sim=None, **options):
        options.setdefault("velodyne_port", free_udp_port())
        options.setdefault("port", 0)
        server = EmulatorServer(sim or KinematicStandIn(), EmulatorOptions(username="operator", password=PASSWORD,
                                                                          **options))
        servers.append(server)
        return server.start()

    yield start
    for server in servers:
        server.stop()


@pytest.fixture
def env_credentials(monkeypatch):
    monkeypatch.setenv("BOSDYN_CLIENT_USERNAME", "operator")
    monkeypatch.setenv("BOSDYN_CLIENT_PASSWORD", PASSWORD)


def sdk_client(server, name):
    """Another client of the emulated robot (the unmodified SDK), logged in and time-synced."""
    import bosdyn.client

    sdk = bosdyn.client.create_standard_sdk(name, cert_resource_glob=str(server.ca_path))
    robot = sdk.create_robot("127.0.0.1")
    robot.update_secure_channel_port(server.port)
    robot.authenticate("operator", PASSWORD, timeout=5)
    robot.time_sync.wait_for_sync(timeout_sec=5)
    return robot


def velocity_durations(server):
    """Durations (s) of every velocity command as the emulator measured them on the robot clock."""
    return [float(m.group(1)) for _, text in server.robot.events
            if (m := re.match(r"velocity \S+ \S+ \S+ for (\S+) s", text))]


def texts(server):
    return [text for _, text in server.robot.events if not text.startswith("velocity")]


def run_cli(server, *extra, password=PASSWORD, timeout=120):
    args = [sys.executable, "-m", "spot_vapor", "run", "--backend", "real", "--hostname", "127.0.0.1",
            "--port", str(server.port), "--ca", str(server.ca_path), "--planner", "dwa", "--json", *extra]
    env = client_env(server.options.velodyne_port, password)
    result = subprocess.run(args, capture_output=True, text=True, timeout=timeout, env=env)
    assert password not in " ".join(args)
    return result


def test_drive_session_with_clock_offset_commands_correctly_and_closes_in_order(emulator, env_credentials):
    server = emulator(clock_offset_s=40.0)
    backend = SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), software_estop=True,
                          real=SpotBackendConfig(velodyne_port=server.options.velodyne_port), log=lambda s: None)
    with backend:
        backend.stand()
        t_end = time.time() + 1.5
        scan = None
        while time.time() < t_end:
            state = backend.read_state()
            scan = backend.read_scan() or scan
            backend.send_velocity(0.5, 0.0, 0.0, 0.5)
            time.sleep(0.05)
        assert abs(state.time_s - time.time()) < 0.5          # robot timestamps converted to local time
        assert state.x > 0.3 and state.battery_current_a > 0   # HAL sign: positive when discharging
        assert scan is not None and scan.source == "vlp16-udp" and scan.has_intensity
        assert scan.points.dtype == np.float32 and scan.points.shape[1] == 4     # the HAL's Scan, as the sim's
    durations = velocity_durations(server)
    assert durations and all(0.3 <= d <= 0.55 for d in durations), durations[:5]   # +40 s offset changed nothing
    order = ["stop", "sit", "safe power off", "lease returned", "estop endpoint 'spot-vapor-software-estop' deregistered"]
    seen = texts(server)
    idx = [seen.index(e) for e in order]
    assert idx == sorted(idx), seen
    assert [step for step, _ in backend.close_steps][-4:] == ["deregister E-Stop endpoint", "stop time sync",
                                                             "stop VLP-16 receiver", "close channels"]
    assert all(result == "ok" for _, result in backend.close_steps)


def test_robot_without_external_estop_is_refused_unless_software_estop(emulator, env_credentials):
    server = emulator()
    backend = SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), log=lambda s: None)
    with pytest.raises(BackendError, match="--software-estop"):
        backend.connect()
    assert "power on" not in texts(server)
    assert "lease returned" not in texts(server) and not any("lease acquired" in e for e in texts(server))
    result = run_cli(server, "--goal", "2", "0")          # the same through `spot-vapor run`
    assert result.returncode == 1 and "--software-estop" in result.stderr and "Traceback" not in result.stderr
    assert "power on" not in texts(server)


@pytest.mark.parametrize("software_estop", [False, True])
def test_an_operator_estop_is_used_and_never_replaced(emulator, env_credentials, software_estop):
    server = emulator(external_estop=True)
    with SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), log=lambda s: None,
                     software_estop=software_estop) as b:
        b.stand()
        assert b.read_state().powered
    assert "safe power off" in texts(server)
    assert not any("estop config replaced" in e for e in texts(server))


@pytest.mark.parametrize("software_estop", [False, True])
def test_an_estop_endpoint_that_stopped_checking_in_is_refused_before_power_on(emulator, env_credentials,
                                                                                software_estop):
    """Another client registered an E-Stop endpoint and went quiet: its timeout has not run out yet, so the stop
    level still reads NONE, but the robot will cut the motors when it does. Refused by name, nothing powered."""
    import bosdyn.client.estop

    server = emulator()
    other = sdk_client(server, "other-client")
    estop = bosdyn.client.estop.EstopEndpoint(other.ensure_client("estop"), "forgotten-estop", 4.0)
    estop.force_simple_setup()
    bosdyn.client.estop.EstopKeepAlive(estop).shutdown()    # one check-in at NONE, then silence
    other.time_sync.stop()
    time.sleep(2.2)                                          # past half its 4 s timeout, before the cut
    backend = SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), log=lambda s: None,
                          software_estop=software_estop)
    with pytest.raises(BackendError, match=r"E-Stop endpoint 'forgotten-estop' .* has not checked in for 2\.\d s of "
                                           r"its 4\.0 s timeout"):
        backend.connect()
    assert "power on" not in texts(server) and not any("lease acquired" in e for e in texts(server))
    assert sum("estop config replaced" in e for e in texts(server)) == 1       # the other client's alone


def test_point_cloud_fallback_has_nan_intensity_and_says_so_loudly(emulator, env_credentials):
    server = emulator(velodyne_port=None)
    lines = []
    real = SpotBackendConfig(velodyne_port=free_udp_port(), scan_wait_s=0.3)
    with SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), software_estop=True,
                     real=real, log=lines.append) as backend:
        time.sleep(0.4)
        scan = backend.read_scan()
        backend.read_scan()
    assert scan.source == "point-cloud-service" and not scan.has_intensity
    assert len(scan.points) == 16 * 900
    # Moved into the body frame: the sensor sits 0.2 m above the body centre, the stand-in's wall at 12 m.
    horizontal = np.hypot(scan.points[:, 0], scan.points[:, 1])
    assert np.allclose(horizontal, 12.0, atol=0.01)
    warnings = [line for line in lines if "NO INTENSITY" in line]
    assert len(warnings) == 1 and "DEGRADED" in warnings[0]


def test_credentials_come_from_the_environment_and_are_never_logged(emulator, monkeypatch, caplog):
    server = emulator()
    monkeypatch.delenv("BOSDYN_CLIENT_USERNAME", raising=False)
    monkeypatch.delenv("BOSDYN_CLIENT_PASSWORD", raising=False)
    monkeypatch.setattr(sys, "stdin", open(os.devnull))
    with pytest.raises(BackendError, match="BOSDYN_CLIENT_USERNAME"):
        SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), log=lambda s: None).connect()
    monkeypatch.setenv("BOSDYN_CLIENT_USERNAME", "operator")
    monkeypatch.setenv("BOSDYN_CLIENT_PASSWORD", PASSWORD + "-wrong")
    lines = []
    caplog.set_level(logging.DEBUG)          # even with the SDK logging every request
    with pytest.raises(BackendError, match="rejected the login") as info:
        SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), software_estop=True,
                    log=lines.append).connect()
    monkeypatch.setenv("BOSDYN_CLIENT_PASSWORD", PASSWORD)
    with SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), software_estop=True,
                     log=lines.append):
        pass
    everything = "\n".join([str(info.value), caplog.text, *lines, *texts(server)])
    assert "login accepted" in texts(server)
    assert PASSWORD not in everything


def test_run_reaches_the_goal_of_a_simple_world_through_the_emulator(tmp_path):
    """`spot-vapor emulate --world open` (PyBullet) + `spot-vapor run --backend real ... --planner dwa`."""
    ca = tmp_path / "ca.pem"
    vport = free_udp_port()
    env = dict(os.environ, BOSDYN_CLIENT_USERNAME="operator", BOSDYN_CLIENT_PASSWORD=PASSWORD)
    emu = subprocess.Popen([sys.executable, "-m", "spot_vapor", "emulate", "--world", "open", "--port", "0",
                            "--velodyne-port", str(vport), "--ca-out", str(ca), "--clock-offset", "-25"],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        port = None
        deadline = time.time() + 90
        emu_lines = []
        while time.time() < deadline:
            line = emu.stdout.readline()
            if not line:
                break
            emu_lines.append(line)
            if m := re.match(r"emulator ready: address 127\.0\.0\.1 port (\d+) ca (\S+)", line):
                port = int(m.group(1))
                break
        assert port, "".join(emu_lines)
        args = [sys.executable, "-m", "spot_vapor", "run", "--backend", "real", "--hostname", "127.0.0.1",
                "--port", str(port), "--ca", str(ca), "--planner", "dwa", "--software-estop", "--world", "open",
                "--json"]
        result = subprocess.run(args, capture_output=True, text=True, timeout=150,
                                env=dict(env, SPOT_VAPOR_VELODYNE_PORT=str(vport)))
    finally:
        emu.terminate()
        try:
            out, _ = emu.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            emu.kill()
            out, _ = emu.communicate()
    emu_log = "".join(emu_lines) + out
    assert result.returncode == 0, result.stdout + result.stderr + emu_log
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["outcome"] == "reached" and summary["backend"] == "real"
    assert "VLP-16 packets" in result.stderr            # intensity came over the UDP path
    for step in ("power on", "stand", "sit", "safe power off", "lease returned", "deregistered"):
        assert step in emu_log
    assert emu_log.index("safe power off") < emu_log.index("lease returned") < emu_log.index("deregistered")
    assert PASSWORD not in result.stdout + result.stderr + emu_log


FAULT_MESSAGES = {
    "lease-takeover": "lease was taken by another client",
    "estop": "E-Stop",
    "drop": "lost connection",
    "stale-scan": "stale",
}


@pytest.mark.parametrize("kind", list(FAULT_MESSAGES))
def test_each_fault_stops_the_robot_and_exits_nonzero_with_a_clear_message(emulator, kind):
    sim = KinematicStandIn()
    server = emulator(sim=sim, faults=(parse_fault(f"{kind}@1.5"),), clock_offset_s=30.0)
    result = run_cli(server, "--software-estop", "--goal", "8", "0")
    assert result.returncode == 1, result.stdout + result.stderr
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["outcome"] == "error"
    assert FAULT_MESSAGES[kind] in summary["message"], summary["message"]
    assert "Traceback" not in result.stderr
    durations = velocity_durations(server)
    assert len(durations) > 5 and max(durations) <= MAX_DURATION_S + 0.02   # no command outlives its duration
    time.sleep(MAX_DURATION_S)
    assert np.allclose(sim.v, 0.0, atol=1e-6), sim.v                       # the robot is standing still
    seen = texts(server)
    assert any(e.startswith("fault:") for e in seen)
    if kind == "stale-scan":    # link and lease intact: the backend sat the robot, powered off, gave the lease back
        assert seen.index("safe power off") < seen.index("lease returned")
    if kind == "estop":         # motors already cut; the lease still goes back
        assert "lease returned" in seen and "power on" not in seen[seen.index("motors cut (E-Stop)"):]
    if kind == "lease-takeover":  # the new holder controls the robot: spot-vapor never takes the lease back
        assert sum(e.startswith(("lease taken by", "lease acquired by")) for e in seen) == 1
    assert PASSWORD not in result.stdout + result.stderr


def test_record_logs_an_operator_driven_session_without_taking_the_lease(emulator, tmp_path):
    """An SDK client (the "tablet") holds the lease and drives; `spot-vapor record` only observes and logs."""
    import threading

    import bosdyn.client.estop
    import bosdyn.client.lease
    from bosdyn.client.robot_command import RobotCommandBuilder, RobotCommandClient, blocking_stand

    from spot_vapor.datasets.rawlog import read_rawlog

    server = emulator(sim=KinematicStandIn(wall_radius_m=4.0))   # a wall close enough to show in the maps
    tablet = sdk_client(server, "tablet")
    estop = bosdyn.client.estop.EstopEndpoint(tablet.ensure_client("estop"), "tablet-estop", 9.0)
    estop.force_simple_setup()
    stop_driving = threading.Event()
    with bosdyn.client.estop.EstopKeepAlive(estop), \
            bosdyn.client.lease.LeaseKeepAlive(tablet.ensure_client("lease"), must_acquire=True, return_at_exit=True):
        tablet.power_on(timeout_sec=10)
        command = tablet.ensure_client(RobotCommandClient.default_service_name)
        blocking_stand(command, timeout_sec=10)

        def drive():
            while not stop_driving.is_set():
                command.robot_command(RobotCommandBuilder.synchro_velocity_command(0.5, 0.0, 0.0),
                                      end_time_secs=time.time() + 0.5)
                stop_driving.wait(0.1)

        driver = threading.Thread(target=drive)
        driver.start()
        try:
            args = [sys.executable, "-m", "spot_vapor", "record", "--backend", "real", "--hostname", "127.0.0.1",
                    "--port", str(server.port), "--ca", str(server.ca_path), "--out", str(tmp_path), "--duration",
                    "3"]
            result = subprocess.run(args, capture_output=True, text=True, timeout=90,
                                    env=client_env(server.options.velodyne_port))
        finally:
            stop_driving.set()
            driver.join()
        tablet.power_off(cut_immediately=False, timeout_sec=10)
    tablet.time_sync.stop()
    assert result.returncode == 0, result.stdout + result.stderr
    (path,) = tmp_path.glob("real-*.vlog")
    log = read_rawlog(path)
    assert log.complete and log.header["source"] == "real"
    ticks = log.ticks
    assert len(ticks) >= 20
    assert ticks["pose"][-1][0] - ticks["pose"][0][0] > 0.8          # the operator drove it forward
    assert np.all(np.isnan(ticks["cmd"]))                            # the tablet's commands are not known
    with_maps = ticks[np.isfinite(ticks["scan_time_s"])]
    assert len(with_maps) > 10 and with_maps["intensity_valid"].all()
    assert float(np.asarray(with_maps["height_map"], np.float32).max()) > 0
    assert float(np.asarray(with_maps["intensity_map"], np.float32).max()) > 0
    assert sum(e.startswith(("lease acquired by", "lease taken by")) for e in texts(server)) == 1   # the tablet's
    assert PASSWORD not in result.stdout + result.stderr


def test_ctrl_c_stops_sits_powers_off_and_releases_everything(emulator):
    import signal

    server = emulator()
    args = [sys.executable, "-m", "spot_vapor", "run", "--backend", "real", "--hostname", "127.0.0.1",
            "--port", str(server.port), "--ca", str(server.ca_path), "--planner", "dwa", "--software-estop",
            "--goal", "8", "0"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=client_env(server.options.velodyne_port))
    try:
        deadline = time.time() + 60
        while len(velocity_durations(server)) < 5 and time.time() < deadline and proc.poll() is None:
            time.sleep(0.05)
        assert len(velocity_durations(server)) >= 5
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130, out + err
    seen = texts(server)
    order = ["stop", "sit", "safe power off", "lease returned", "estop endpoint 'spot-vapor-software-estop' deregistered"]
    idx = [seen.index(e) for e in order]
    assert idx == sorted(idx), seen
    assert not server.robot.motors_on and not server.robot.lease.owner


def test_no_command_takes_credentials_on_its_command_line():
    from spot_vapor.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    for name in ("run", "record", "emulate"):
        flags = [flag for action in sub.choices[name]._actions for flag in action.option_strings]
        assert not [f for f in flags if "pass" in f or "user" in f or "token" in f], (name, flags)


def test_odom_pose_and_body_velocity_come_through_the_transforms_snapshot(emulator, env_credentials):
    sim = KinematicStandIn()
    sim.x, sim.y, sim.yaw = 1.0, -2.0, 2.5          # a pose far from identity: any frame mix-up shows
    server = emulator(sim=sim)
    with SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(server.ca_path), software_estop=True,
                     real=SpotBackendConfig(velodyne_port=server.options.velodyne_port), log=lambda s: None) as b:
        b.stand()
        first = b.read_state()
        assert (first.x, first.y, first.yaw) == pytest.approx((1.0, -2.0, 2.5), abs=1e-6)
        for _ in range(12):
            b.send_velocity(0.5, 0.0, 0.0, 0.5)
            time.sleep(0.05)
        state = b.read_state()
    assert state.vx == pytest.approx(0.5, abs=0.02) and abs(state.vy) < 0.02
    heading = np.arctan2(state.y - first.y, state.x - first.x)
    assert abs((heading - 2.5 + np.pi) % (2 * np.pi) - np.pi) < 0.05      # it moved along its own x axis
    assert list(state.joint_position) == pytest.approx(list(np.linspace(-0.5, 0.5, 12)))
    assert state.foot_contact.tolist() == [True] * 4


def test_a_wrong_ca_or_port_is_a_clear_error(emulator, env_credentials, tmp_path):
    server = emulator()
    other = emulator()
    for port, ca in ((server.port, str(other.ca_path)), (server.port, str(tmp_path / "missing.pem"))):
        backend = SpotBackend(None, "127.0.0.1", port=port, ca_path=ca, software_estop=True, log=lambda s: None)
        with pytest.raises(BackendError, match="cannot reach the robot|no such CA"):
            backend.connect()
    assert "login accepted" not in texts(server)


def free_tcp_port_containing(digits: str) -> int:
    for port in (int(f"{prefix}{digits}{suffix}") for prefix in (1, 2, 3, 4) for suffix in range(10)):
        with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
            try:
                s.bind(("127.0.0.1", port))
            except OSError:
                continue
        return port
    pytest.skip(f"no free port containing {digits}")


@pytest.mark.parametrize("digits", ["429", "502"])
def test_a_wrong_ca_is_a_clear_error_whatever_the_port_number(emulator, env_credentials, digits):
    """The SDK reads HTTP codes 429 and 502 out of gRPC's details, which hold the port: this failed in CI once."""
    server = emulator(port=free_tcp_port_containing(digits))
    other = emulator()
    backend = SpotBackend(None, "127.0.0.1", port=server.port, ca_path=str(other.ca_path), software_estop=True,
                          log=lambda s: None)
    with pytest.raises(BackendError, match="cannot reach the robot"):
        backend.connect()
