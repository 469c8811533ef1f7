"""The Spot API emulator speaks the real Spot API to the unmodified bosdyn-client, with the semantics that matter.

Servers run in-process on 127.0.0.1 (port 0) over the kinematic stand-in unless a test needs physics, and are stopped
by the fixture on every path.
"""

import re
import signal
import subprocess
import sys
import time

import bosdyn.client
import bosdyn.client.estop
import bosdyn.client.exceptions
import bosdyn.client.lease
import pytest
from bosdyn.client.auth import InvalidLoginError
from bosdyn.client.exceptions import UnauthenticatedError
from bosdyn.client.frame_helpers import get_a_tform_b
from bosdyn.client.power import EstoppedError
from bosdyn.client.robot_command import (ExpiredError, RobotCommandBuilder, RobotCommandClient, TooDistantError,
                                         blocking_sit, blocking_stand)
from bosdyn.client.robot_state import RobotStateClient

from spot_vapor.sim.emulator.server import EmulatorOptions, EmulatorServer
from spot_vapor.sim.emulator.standin import KinematicStandIn


@pytest.fixture
def emulator(request):
    servers = []

    def start(**options):
        sim = options.pop("sim", None) or KinematicStandIn()
        server = EmulatorServer(sim, EmulatorOptions(port=0, velodyne_port=None, **options))
        servers.append(server)
        return server.start()

    yield start
    for server in servers:
        server.stop()


def sdk_robot(server, name="test-client", login=True):
    sdk = bosdyn.client.create_standard_sdk(name, cert_resource_glob=str(server.ca_path))
    robot = sdk.create_robot("127.0.0.1")
    robot.update_secure_channel_port(server.port)
    if login:
        robot.authenticate("user", "password", timeout=5)
        robot.time_sync.wait_for_sync(timeout_sec=5)
    return robot


def events(server):
    return [text for _, text in server.robot.events if not text.startswith("velocity")]


def test_hello_spot_style_session_runs_unmodified(emulator):
    """The SDK's hello_spot flow: login, time sync, E-Stop, lease, power on, stand, drive, state, cloud, sit, off."""
    server = emulator(clock_offset_s=45.0)
    robot = sdk_robot(server)
    skew = robot.time_sync.get_robot_clock_skew()
    assert abs(skew.seconds + skew.nanos * 1e-9 - 45.0) < 0.05
    estop = bosdyn.client.estop.EstopEndpoint(robot.ensure_client("estop"), "hello-estop", 9.0)
    estop.force_simple_setup()
    with bosdyn.client.estop.EstopKeepAlive(estop):
        assert not robot.is_estopped()
        with bosdyn.client.lease.LeaseKeepAlive(robot.ensure_client("lease"), must_acquire=True, return_at_exit=True):
            robot.power_on(timeout_sec=20)
            assert robot.is_powered_on()
            command = robot.ensure_client(RobotCommandClient.default_service_name)
            blocking_stand(command, timeout_sec=10)
            for _ in range(10):
                command.robot_command(RobotCommandBuilder.synchro_velocity_command(0.6, 0.0, 0.0),
                                      end_time_secs=time.time() + 0.5)
                time.sleep(0.1)
            state = robot.ensure_client(RobotStateClient.default_service_name).get_robot_state()
            odom_t_body = get_a_tform_b(state.kinematic_state.transforms_snapshot, "odom", "body")
            assert odom_t_body.x > 0.3
            assert [j.name for j in state.kinematic_state.joint_states][:3] == ["fl.hx", "fl.hy", "fl.kn"]
            assert state.battery_states[0].current.value < 0       # the SDK's sign: negative when discharging
            cloud = robot.ensure_client("velodyne-point-cloud").get_point_cloud_from_sources(["velodyne-point-cloud"])
            assert cloud[0].point_cloud.num_points == 16 * 900
            blocking_sit(command, timeout_sec=10)
            robot.power_off(cut_immediately=False, timeout_sec=20)
            assert not robot.is_powered_on()
    robot.time_sync.stop()
    seen = events(server)
    order = ["login accepted", "power on", "stand", "sit", "safe power off", "lease returned"]
    positions = [next(i for i, e in enumerate(seen) if e == want) for want in order]
    assert positions == sorted(positions), seen


def test_tokens_and_credentials_are_checked(emulator):
    server = emulator()
    robot = sdk_robot(server, login=False)
    with pytest.raises(InvalidLoginError):
        robot.authenticate("user", "wrong", timeout=5)
    with pytest.raises(UnauthenticatedError):
        robot.ensure_client("robot-state").get_robot_state(timeout=5)   # no token
    assert "login rejected" in events(server)


def test_velocity_is_honoured_until_its_end_time_and_stale_or_distant_ends_are_refused(emulator):
    server = emulator(clock_offset_s=-30.0)
    robot = sdk_robot(server)
    estop = bosdyn.client.estop.EstopEndpoint(robot.ensure_client("estop"), "e", 9.0)
    estop.force_simple_setup()
    with bosdyn.client.estop.EstopKeepAlive(estop), \
            bosdyn.client.lease.LeaseKeepAlive(robot.ensure_client("lease"), must_acquire=True):
        robot.power_on(timeout_sec=10)
        command = robot.ensure_client(RobotCommandClient.default_service_name)
        blocking_stand(command, timeout_sec=10)
        velocity = RobotCommandBuilder.synchro_velocity_command(0.8, 0.0, 0.0)
        with pytest.raises(ExpiredError):
            command.robot_command(velocity, end_time_secs=time.time() - 0.5)
        with pytest.raises(TooDistantError):
            command.robot_command(velocity, end_time_secs=time.time() + 60)
        sent = time.time()
        command.robot_command(velocity, end_time_secs=sent + 0.4)
        sim = server.robot.sim
        time.sleep(0.25)
        assert sim.v[0] > 0.2                      # moving while the command lives
        time.sleep(0.8)                            # 0.4 s end + deceleration (2 m/s^2 from <= 0.8 m/s)
        assert abs(sim.v[0]) < 1e-6               # stopped by itself when the command ended
        robot.power_off(cut_immediately=False, timeout_sec=10)
    robot.time_sync.stop()


def test_estop_endpoint_going_silent_cuts_the_motors(emulator):
    server = emulator()
    robot = sdk_robot(server)
    estop = bosdyn.client.estop.EstopEndpoint(robot.ensure_client("estop"), "short", 1.0)
    estop.force_simple_setup()
    keepalive = bosdyn.client.estop.EstopKeepAlive(estop)
    with bosdyn.client.lease.LeaseKeepAlive(robot.ensure_client("lease"), must_acquire=True):
        robot.power_on(timeout_sec=10)
        assert server.robot.motors_on
        keepalive.shutdown()                        # the endpoint stops checking in
        deadline = time.time() + 5
        while server.robot.motors_on and time.time() < deadline:
            time.sleep(0.05)
        assert not server.robot.motors_on
        assert robot.is_estopped()
        with pytest.raises(EstoppedError):
            robot.power_on(timeout_sec=5)
    robot.time_sync.stop()
    assert any("silent" in e for e in events(server))


def test_the_emulated_operator_estop_reports_itself_checking_in(emulator):
    """The system status gives each endpoint's time since its last valid check-in, which a client reads to refuse
    a silent endpoint: the emulated operator E-Stop must not look silent however long the emulator has run."""
    server = emulator(external_estop=True)
    robot = sdk_robot(server)
    time.sleep(0.5)
    (item,) = robot.ensure_client("estop").get_status(timeout=5).endpoints
    assert item.endpoint.name == "emulated-operator-estop"
    assert item.time_since_valid_response.seconds + item.time_since_valid_response.nanos * 1e-9 < 0.1
    robot.time_sync.stop()


def test_without_any_estop_endpoint_the_robot_is_estopped(emulator):
    server = emulator()
    robot = sdk_robot(server)
    assert robot.is_estopped()
    with bosdyn.client.lease.LeaseKeepAlive(robot.ensure_client("lease"), must_acquire=True):
        with pytest.raises(EstoppedError):
            robot.power_on(timeout_sec=5)
    robot.time_sync.stop()


def test_lease_is_exclusive_and_a_takeover_makes_the_old_lease_older(emulator):
    server = emulator(external_estop=True)
    first, second = sdk_robot(server, "first"), sdk_robot(server, "second")
    first_lease = first.ensure_client("lease")
    first_lease.acquire()
    with pytest.raises(bosdyn.client.lease.ResourceAlreadyClaimedError):
        second.ensure_client("lease").acquire()
    second.ensure_client("lease").take()
    with pytest.raises(bosdyn.client.exceptions.LeaseUseError):
        first.power_on(timeout_sec=5)
    for robot in (first, second):
        robot.time_sync.stop()


def test_emulate_command_prints_its_address_and_stops_on_sigterm(tmp_path):
    ca = tmp_path / "ca.pem"
    proc = subprocess.Popen([sys.executable, "-m", "spot_vapor", "emulate", "--kinematic", "--port", "0",
                             "--velodyne-port", "-1", "--ca-out", str(ca)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        line = ""
        deadline = time.time() + 60
        while time.time() < deadline:
            line = proc.stdout.readline()
            if line.startswith("emulator ready:") or not line:
                break
        match = re.match(r"emulator ready: address 127\.0\.0\.1 port (\d+) ca (\S+)", line)
        assert match, line
        assert match.group(2) == str(ca) and ca.read_text().startswith("-----BEGIN CERTIFICATE-----")
        port = int(match.group(1))
        assert port > 0
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=20) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_a_bad_fault_spec_is_a_clear_error():
    result = subprocess.run([sys.executable, "-m", "spot_vapor", "emulate", "--kinematic", "--fault", "meteor@3"],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "lease-takeover" in result.stderr and "meteor" in result.stderr
