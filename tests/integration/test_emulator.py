"""The Spot API emulator speaks the real Spot API to the unmodified bosdyn-client, with the semantics that matter.

Servers run in-process on 127.0.0.1 (port 0) over the kinematic stand-in unless a test needs physics, and are stopped
by the fixture on every path.
"""

import contextlib
import io
import json
import math
import re
import signal
import subprocess
import sys
import time

import bosdyn.client
import bosdyn.client.estop
import bosdyn.client.exceptions
import bosdyn.client.lease
import bosdyn.geometry
import numpy as np
import pytest
from bosdyn.api import (basic_command_pb2, geometry_pb2, image_pb2, power_pb2, time_sync_pb2, trajectory_pb2)
from bosdyn.api.spot import robot_command_pb2 as spot_command_pb2
from bosdyn.client import math_helpers
from bosdyn.client.auth import InvalidLoginError
from bosdyn.client.exceptions import InvalidRequestError, UnauthenticatedError
from bosdyn.client.frame_helpers import (BODY_FRAME_NAME, GRAV_ALIGNED_BODY_FRAME_NAME, ODOM_FRAME_NAME,
                                         VISION_FRAME_NAME, get_a_tform_b, get_se2_a_tform_b)
from bosdyn.client.image import ImageClient, UnknownImageSourceError, build_image_request
from bosdyn.client.power import EstoppedError, PowerClient, power_off_robot
from bosdyn.client.robot_command import (ExpiredError, RobotCommandBuilder, RobotCommandClient, TooDistantError,
                                         UnknownFrameError, blocking_sit, blocking_stand)
from bosdyn.client.robot_state import RobotStateClient
from bosdyn.client.time_sync import TimeSyncClient
from bosdyn.util import seconds_to_duration
from PIL import Image as PilImage

from spot_vapor.emulator.server import EmulatorOptions, EmulatorServer
from spot_vapor.emulator.standin import KinematicStandIn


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


# ---- the SDK examples' sequences, on the physics --------------------------------------------------------------------
def physics(**sim_options):
    """The PyBullet simulator on the open world, as `spot-vapor emulate --world open` runs it."""
    from spot_vapor.config import load_config
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.sim.world import load_world, resolve_world

    config = load_config(None)
    return SimBackend(load_world(resolve_world("open")), config.sim, seed=0, **sim_options), config


@contextlib.contextmanager
def standing(robot, own_estop: bool = False):
    """What every example does first: (an E-Stop endpoint of its own,) the lease, motors on, stand. Yields the
    command client; returns the lease and stops time sync at the end."""
    with contextlib.ExitStack() as stack:
        if own_estop:
            estop = bosdyn.client.estop.EstopEndpoint(robot.ensure_client("estop"), "test-estop", 9.0)
            estop.force_simple_setup()
            stack.enter_context(bosdyn.client.estop.EstopKeepAlive(estop))
        stack.enter_context(bosdyn.client.lease.LeaseKeepAlive(robot.ensure_client("lease"), must_acquire=True,
                                                               return_at_exit=True))
        robot.power_on(timeout_sec=20)
        command = robot.ensure_client(RobotCommandClient.default_service_name)
        blocking_stand(command, timeout_sec=10)
        yield command
    robot.time_sync.stop()


def wait_feedback(command, command_id, done, timeout=10.0):
    """Poll a command's feedback until ``done(feedback)``; returns the feedbacks seen."""
    seen, deadline = [], time.time() + timeout
    while time.time() < deadline:
        seen.append(command.robot_command_feedback(command_id).feedback)
        if done(seen[-1]):
            return seen
        time.sleep(0.05)
    raise AssertionError(f"no such feedback within {timeout} s; last: {seen[-1] if seen else None}")


def euler_zxy(snapshot, a, b):
    pose = get_a_tform_b(snapshot, a, b)
    return pose, pose.rot.to_yaw(), pose.rot.to_roll(), pose.rot.to_pitch()


def test_hello_spot_sequence_twists_pitches_images_comments_and_powers_off(emulator, tmp_path):
    """hello_spot: stand twisted (footprint_R_body yaw), a body trajectory in odom relative to flat_body, an image,
    an operator comment, sit, safe power off; the body really turns and pitches in the simulator."""
    sim, config = physics(visuals=True)
    server = emulator(sim=sim, locomotion=config.sim.locomotion, data_buffer_out=str(tmp_path / "buffer.jsonl"))
    robot = sdk_robot(server, "hello")
    with standing(robot, own_estop=True) as command:
        state_client = robot.ensure_client(RobotStateClient.default_service_name)
        cached = state_client.get_robot_state().kinematic_state.transforms_snapshot
        edges = cached.child_to_parent_edge_map
        assert edges["flat_body"].parent_frame_name == "body" and edges["gpe"].parent_frame_name == "odom"
        odom_t_flat = get_a_tform_b(cached, ODOM_FRAME_NAME, GRAV_ALIGNED_BODY_FRAME_NAME)
        assert 0.45 < odom_t_flat.z < 0.55 and abs(get_a_tform_b(cached, ODOM_FRAME_NAME, "gpe").z) < 1e-9

        twist = command.robot_command(RobotCommandBuilder.synchro_stand_command(
            footprint_R_body=bosdyn.geometry.EulerZXY(yaw=0.4, roll=0.0, pitch=0.0)))
        wait_feedback(command, twist, lambda fb: fb.synchronized_feedback.mobility_command_feedback.stand_feedback
                      .status == basic_command_pb2.StandCommand.Feedback.STATUS_IS_STANDING)
        snapshot = state_client.get_robot_state().kinematic_state.transforms_snapshot
        _, yaw, roll, pitch = euler_zxy(snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME)
        assert abs(yaw - 0.4) < 0.03 and abs(roll) < 0.02 and abs(pitch) < 0.02
        _, flat_yaw, flat_roll, flat_pitch = euler_zxy(snapshot, ODOM_FRAME_NAME, GRAV_ALIGNED_BODY_FRAME_NAME)
        assert abs(flat_yaw - yaw) < 1e-6 and flat_roll == pytest.approx(0, abs=1e-9)

        # Forward 7.5 cm and pitched 0.25 rad from t = 0.5 to 1.0 s, back to nominal at 1.5 s: absolute poses in odom.
        pitched = math_helpers.SE3Pose(x=0.075, y=0, z=0, rot=math_helpers.Quat.from_pitch(0.25))
        nominal = math_helpers.SE3Pose(0, 0, 0, math_helpers.Quat())
        points = [trajectory_pb2.SE3TrajectoryPoint(pose=(odom_t_flat * pose).to_proto(),
                                                    time_since_reference=seconds_to_duration(t))
                  for t, pose in ((0.5, pitched), (1.0, pitched), (1.5, nominal))]
        body_control = spot_command_pb2.BodyControlParams(body_pose=spot_command_pb2.BodyControlParams.BodyPose(
            root_frame_name=ODOM_FRAME_NAME, base_offset_rt_root=trajectory_pb2.SE3Trajectory(points=points)))
        params = spot_command_pb2.MobilityParams(body_control=body_control)
        started = time.time()
        body_cmd = command.robot_command(RobotCommandBuilder.synchro_stand_command(params=params))
        time.sleep(max(0.0, started + 0.85 - time.time()))
        snapshot = state_client.get_robot_state().kinematic_state.transforms_snapshot
        body, yaw, _, pitch = euler_zxy(snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME)
        assert abs(pitch - 0.25) < 0.06 and abs(yaw) < 0.05            # the twist is gone: the pose is absolute
        assert abs(body.x - (odom_t_flat.x + 0.075)) < 0.03
        wait_feedback(command, body_cmd, lambda fb: fb.synchronized_feedback.mobility_command_feedback.stand_feedback
                      .status == basic_command_pb2.StandCommand.Feedback.STATUS_IS_STANDING)
        assert time.time() - started >= 1.5
        _, _, _, pitch = euler_zxy(state_client.get_robot_state().kinematic_state.transforms_snapshot,
                                   ODOM_FRAME_NAME, BODY_FRAME_NAME)
        assert abs(pitch) < 0.02

        images = robot.ensure_client(ImageClient.default_service_name)
        assert "frontleft_fisheye_image" in [s.name for s in images.list_image_sources()]
        shot = images.get_image_from_sources(["frontleft_fisheye_image"])[0].shot
        picture = np.asarray(PilImage.open(io.BytesIO(shot.image.data)))
        assert picture.shape == (120, 160) and picture.std() > 5        # ground and sky, greyscale

        robot.operator_comment("hello from the test")
        blocking_sit(command, timeout_sec=10)
        robot.power_off(cut_immediately=False, timeout_sec=20)
        assert not robot.is_powered_on()
    lines = [json.loads(line) for line in (tmp_path / "buffer.jsonl").read_text().splitlines()]
    assert lines[0] == {"format": "spot-vapor-emulator-data-buffer/1"}
    assert lines[1]["kind"] == "operator_comment" and lines[1]["message"] == "hello from the test"


def test_frame_trajectory_of_a_metre_and_ninety_degrees_ends_at_the_goal(emulator):
    """frame_trajectory_command --dx 1 --dyaw 90 in odom: tracked by the simulated robot, GOING_TO_GOAL first, then
    AT_GOAL and settled, within 3 cm and 0.03 rad of the goal."""
    sim, config = physics()
    server = emulator(sim=sim, locomotion=config.sim.locomotion, external_estop=True)
    robot = sdk_robot(server, "trajectory")
    with standing(robot) as command:
        state_client = robot.ensure_client(RobotStateClient.default_service_name)
        snapshot = state_client.get_robot_state().kinematic_state.transforms_snapshot
        start = get_se2_a_tform_b(snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME)
        goal = start * math_helpers.SE2Pose(1.0, 0.0, math.pi / 2)
        cmd = RobotCommandBuilder.synchro_se2_trajectory_point_command(goal.x, goal.y, goal.angle, ODOM_FRAME_NAME)
        cmd_id = command.robot_command(cmd, end_time_secs=time.time() + 10.0)
        traj = basic_command_pb2.SE2TrajectoryCommand.Feedback
        seen = wait_feedback(command, cmd_id, lambda fb: (
            fb.synchronized_feedback.mobility_command_feedback.se2_trajectory_feedback.status == traj.STATUS_AT_GOAL
            and fb.synchronized_feedback.mobility_command_feedback.se2_trajectory_feedback.body_movement_status
            == traj.BODY_STATUS_SETTLED), timeout=9.0)
        mobility = [fb.synchronized_feedback.mobility_command_feedback for fb in seen]
        assert all(m.status == basic_command_pb2.RobotCommandFeedbackStatus.STATUS_PROCESSING for m in mobility)
        assert mobility[0].se2_trajectory_feedback.status == traj.STATUS_GOING_TO_GOAL
        snapshot = state_client.get_robot_state().kinematic_state.transforms_snapshot
        reached = get_se2_a_tform_b(snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME)
        assert math.hypot(reached.x - goal.x, reached.y - goal.y) < 0.03
        assert abs(math_helpers.angle_diff(reached.angle, goal.angle)) < 0.03
        # A newer command overrides it.
        command.robot_command(RobotCommandBuilder.stop_command())
        assert (command.robot_command_feedback(cmd_id).feedback.synchronized_feedback.mobility_command_feedback.status
                == basic_command_pb2.RobotCommandFeedbackStatus.STATUS_COMMAND_OVERRIDDEN)


def test_a_trajectory_stops_at_its_end_time_and_velocities_hold_their_frame(emulator):
    server = emulator(external_estop=True)
    robot = sdk_robot(server)
    with standing(robot) as command:
        sim = server.robot.sim
        far = RobotCommandBuilder.synchro_se2_trajectory_point_command(20.0, 0.0, 0.0, VISION_FRAME_NAME)
        cmd_id = command.robot_command(far, end_time_secs=time.time() + 1.0)
        wait_feedback(command, cmd_id, lambda fb: fb.synchronized_feedback.mobility_command_feedback.status
                      == basic_command_pb2.RobotCommandFeedbackStatus.STATUS_COMMAND_TIMED_OUT, timeout=3.0)
        time.sleep(0.8)
        assert 0.2 < sim.x < 1.2 and abs(sim.v[0]) < 1e-6            # it went, and stopped at the end time
        # Turned a quarter left, a velocity along odom x moves it along odom x (its body's -y).
        sim.yaw = math.pi / 2
        x0, y0 = sim.x, sim.y
        command.robot_command(RobotCommandBuilder.synchro_velocity_command(0.5, 0.0, 0.0, frame_name=ODOM_FRAME_NAME),
                              end_time_secs=time.time() + 1.0)
        time.sleep(1.0)
        assert sim.x - x0 > 0.15 and abs(sim.y - y0) < 0.02
        with pytest.raises(UnknownFrameError):
            command.robot_command(RobotCommandBuilder.synchro_velocity_command(0.5, 0, 0, frame_name="hand"),
                                  end_time_secs=time.time() + 1.0)
        robot.power_off(cut_immediately=False, timeout_sec=10)


def test_body_offsets_beyond_the_limits_are_rejected_and_stance_and_self_right_answer(emulator):
    server = emulator(external_estop=True)
    robot = sdk_robot(server)
    with standing(robot) as command:
        with pytest.raises(InvalidRequestError) as rejected:
            command.robot_command(RobotCommandBuilder.synchro_stand_command(
                footprint_R_body=bosdyn.geometry.EulerZXY(yaw=1.2)))
        assert "yaw 1.200" in rejected.value.response.message
        with pytest.raises(InvalidRequestError) as rejected:
            command.robot_command(RobotCommandBuilder.synchro_stand_command(body_height=0.5))
        assert "z 0.500" in rejected.value.response.message
        command.robot_command(RobotCommandBuilder.synchro_stand_command(body_height=-0.1))
        assert server.robot.sim.body_offset.target.z == pytest.approx(-0.1)
        # stance_in_place: the feet at +-0.3 m round the body, in vision; one a metre off is out of reach.
        vision_t_body = get_se2_a_tform_b(robot.get_frame_tree_snapshot(), VISION_FRAME_NAME,
                                          GRAV_ALIGNED_BODY_FRAME_NAME)
        feet = [vision_t_body * math_helpers.SE2Pose(x, y, 0) for x, y in ((0.3, 0.3), (0.3, -0.3), (-0.3, 0.3),
                                                                            (-0.3, -0.3))]
        stance_fb = basic_command_pb2.StanceCommand.Feedback
        for offset, want in ((0.0, stance_fb.STATUS_STANCED), (1.0, stance_fb.STATUS_TOO_FAR_AWAY)):
            positions = [f.position for f in feet[:3]] + [geometry_pb2.Vec2(x=feet[3].x + offset, y=feet[3].y)]
            stance = RobotCommandBuilder.stance_command(VISION_FRAME_NAME, *positions)
            stance.synchronized_command.mobility_command.stance_request.end_time.CopyFrom(
                robot.time_sync.robot_timestamp_from_local_secs(time.time() + 5))
            cmd_id = command.robot_command(stance)
            wait_feedback(command, cmd_id, lambda fb: fb.synchronized_feedback.mobility_command_feedback
                          .stance_feedback.status == want, timeout=3.0)
        cmd_id = command.robot_command(RobotCommandBuilder.selfright_command())
        assert (command.robot_command_feedback(cmd_id).feedback.full_body_feedback.selfright_feedback.status
                == basic_command_pb2.SelfRightCommand.Feedback.STATUS_COMPLETED)
        assert not server.robot.standing                                  # upright already: it sits, ready
        robot.power_off(cut_immediately=False, timeout_sec=10)


def test_images_from_every_source_come_from_the_render_process(emulator):
    """Every source, visual (JPEG and RAW) and depth, rendered by the RenderWorker as `emulate` runs it: the depth
    at a camera's centre is the ground along its optical axis; each shot carries the camera frame and intrinsics."""
    from spot_vapor.emulator.renderer import RenderWorker
    from spot_vapor.emulator.services.image import CAMERAS

    sim, config = physics()
    server = emulator(sim=sim, locomotion=config.sim.locomotion, image_size=(160, 120),
                      renderer=RenderWorker(sim.world, config.sim, 0))
    robot = sdk_robot(server, "images")
    images = robot.ensure_client(ImageClient.default_service_name)
    sources = [s.name for s in images.list_image_sources()]
    cameras = ("frontleft", "frontright", "left", "right", "back")
    assert sorted(sources) == sorted([f"{c}_fisheye_image" for c in cameras] + [f"{c}_depth" for c in cameras])
    requests = [build_image_request(name) for name in sources]
    requests += [build_image_request("back_fisheye_image", image_format=image_pb2.Image.FORMAT_RAW,
                                     pixel_format=image_pb2.Image.PIXEL_FORMAT_RGB_U8)]
    responses = images.get_image(requests)
    state = robot.ensure_client(RobotStateClient.default_service_name).get_robot_state()
    body_z = get_a_tform_b(state.kinematic_state.transforms_snapshot, ODOM_FRAME_NAME, BODY_FRAME_NAME).z
    for response in responses:
        shot, source = response.shot, response.source
        assert response.status == image_pb2.ImageResponse.STATUS_OK
        assert (shot.image.cols, shot.image.rows) == (160, 120) and source.pinhole.intrinsics.focal_length.x > 0
        odom_t_camera = get_a_tform_b(shot.transforms_snapshot, ODOM_FRAME_NAME, shot.frame_name_image_sensor)
        assert odom_t_camera is not None
        if source.image_type == image_pb2.ImageSource.IMAGE_TYPE_DEPTH:
            depth = np.frombuffer(shot.image.data, np.uint16).reshape(120, 160) / source.depth_scale
            camera = CAMERAS[source.name[:-len("_depth")]]
            tilt = math.asin(-camera.rot.to_matrix()[2, 2])                # optical axis below the horizon
            expected = (body_z + camera.z) / math.sin(tilt)
            assert depth[55:65, 75:85].mean() == pytest.approx(expected, rel=0.06)
        elif shot.image.format == image_pb2.Image.FORMAT_RAW:
            assert len(shot.image.data) == 160 * 120 * 3
        else:
            assert np.asarray(PilImage.open(io.BytesIO(shot.image.data))).shape == (120, 160)
    with pytest.raises(UnknownImageSourceError):
        images.get_image_from_sources(["hand_color_image"])
    robot.time_sync.stop()


def robot_time_sync_update(robot):
    """A time-sync update as a new client sends it: no clock identifier, no previous round trip."""
    return robot.ensure_client(TimeSyncClient.default_service_name).get_time_sync_update(None, "")


def test_time_sync_is_per_client_and_the_state_services_answer(emulator):
    """Each client gets its own clock identifier (carrying this run's id) and estimate; hardware configuration,
    link models, metrics, ResetSafetyStop and power off by REQUEST_OFF_ROBOT are served."""
    server = emulator(external_estop=True)
    first, second = sdk_robot(server, "first"), sdk_robot(server, "second")
    ids = {first.time_sync.endpoint.clock_identifier, second.time_sync.endpoint.clock_identifier}
    assert len(ids) == 2 and all(i.startswith(server.robot.run_id + "-") for i in ids)
    fresh = robot_time_sync_update(second)
    assert fresh.state.status == time_sync_pb2.TimeSyncState.STATUS_MORE_SAMPLES_NEEDED
    assert fresh.clock_identifier not in ids
    state_client = first.ensure_client(RobotStateClient.default_service_name)
    hardware = state_client.get_hardware_config_with_link_info()
    names = [link.name for link in hardware.skeleton.links]
    assert "body" in names and "fl.uleg" in names and "<robot" in hardware.skeleton.urdf
    assert all(link.obj_model.file_contents.count("\nf ") >= 12 for link in hardware.skeleton.links)
    with bosdyn.client.lease.LeaseKeepAlive(first.ensure_client("lease"), must_acquire=True):
        power = first.ensure_client(PowerClient.default_service_name)
        response = power.reset_safety_stop(power_pb2.ResetSafetyStopRequest.SAFETY_STOP_PRIMARY)
        assert response.status == power_pb2.ResetSafetyStopResponse.STATUS_OK
        first.power_on(timeout_sec=10)
        command = first.ensure_client(RobotCommandClient.default_service_name)
        blocking_stand(command, timeout_sec=10)
        command.robot_command(RobotCommandBuilder.synchro_velocity_command(0.8, 0, 0), end_time_secs=time.time() + 1)
        time.sleep(1.2)
        metrics = {m.label: m for m in state_client.get_robot_metrics().metrics}
        assert metrics["distance"].float_value > 0.3 and metrics["electric power time"].duration.seconds >= 1
        charge = state_client.get_robot_state().battery_states[0].charge_percentage.value
        assert 99.0 < charge < 100.0
        power_off_robot(power, timeout_sec=10)
        assert not first.is_powered_on()
    for robot in (first, second):
        robot.time_sync.stop()
