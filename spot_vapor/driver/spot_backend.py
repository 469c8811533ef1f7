"""The real Spot behind the HAL, over the unmodified bosdyn-client.

Constructor (what driver/factory.py calls)::

    SpotBackend(config, hostname, port=None, ca_path=None, software_estop=False, *, real=None, log=None,
                take_control=True)

    config          the composed Config (spot_vapor.config.Config); ``config.real`` (a SpotBackendConfig) is used
                    when present, else ``real``, else SpotBackendConfig() defaults (config/spot.py)
    hostname        robot address (127.0.0.1 for `spot-vapor emulate`)
    port            secure-channel port (None: the SDK's 443; the emulator prints its own)
    ca_path         CA certificate for the robot's TLS (None: the SDK's bundled Boston Dynamics CA)
    software_estop  register and keep alive an E-Stop endpoint of our own when the robot has none (an operator's
                    registered endpoint is never replaced: it is used instead); without it an operator's E-Stop
                    endpoint must already be registered and released, or the backend refuses to power on
    log             callable(str) for progress lines (default: stderr)
    take_control    False: observe only (`spot-vapor record` while an operator drives): no lease, no E-Stop, no
                    power; stand() and send_velocity() refuse

Credentials come from BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD or an interactive prompt (getpass); never a
command-line argument, never logged, not kept after login.

Lifecycle (Backend protocol, driver/base.py):
- ``connect()``: SDK, login, time sync (waits for an estimate), directory, E-Stop check (or our own endpoint +
  keep-alive), body lease + LeaseKeepAlive, VLP-16 UDP receiver, body_tform_sensor from the point-cloud service.
- ``stand()``: power on (refused without an active E-Stop, or when a registered endpoint has stopped checking in),
  blocking stand.
- ``send_velocity(vx, vy, wz, duration_s)``: ``synchro_velocity_command`` with ``end_time_secs = now + duration``
  (local clock; the SDK converts it to robot time with the time-sync estimate), duration at most
  ``max_command_duration_s`` (0.6 s): if the controller dies the robot stops by itself.
- ``read_state()``: robot state -> RobotState (robot timestamps converted to local time); raises BackendError when the
  robot reports an E-Stop or lost motor power after stand().
- ``read_scan()``: the newest VLP-16 sweep (xyz + intensity, body frame); when no packet arrived within
  ``scan_wait_s`` of connecting, the point-cloud service with intensity NaN, announced loudly once; raises
  BackendError when the newest scan is older than ``stale_scan_s``.
- ``close()`` (every exit path, idempotent): stop, sit, safe power off, return the lease, end the E-Stop keep-alive
  (and deregister our endpoint), stop time sync. Each step is bounded by ``rpc_timeout_s``; when the link is gone the
  remaining RPC steps are skipped (they could only time out) and local clean-up still runs.
SDK errors become BackendError with one clear sentence (driver/spot_errors.py), after a best-effort stop.
"""

from __future__ import annotations

import getpass
import logging
import math
import os
import sys
import threading
import time

import numpy as np

from spot_vapor.driver.base import BackendBase
from spot_vapor.config.spot import SpotBackendConfig
from spot_vapor.core.types import BackendError, RobotState, Scan

USERNAME_ENV = "BOSDYN_CLIENT_USERNAME"
PASSWORD_ENV = "BOSDYN_CLIENT_PASSWORD"
VELODYNE_PORT_ENV = "SPOT_VAPOR_VELODYNE_PORT"
LOOPBACK_HOSTS = ("127.0.0.1", "localhost", "::1")
LOCAL_STEP_TIMEOUT_S = 3.0
# An E-Stop endpoint silent for more than this share of its timeout is not checking in (the SDK's keep-alive checks
# in every third of it): it would cut the motors when the timeout runs out.
SILENT_ESTOP_FRACTION = 0.5


def read_credentials() -> tuple[str, str]:
    """(username, password) from the environment, else an interactive prompt; BackendError when neither exists."""
    username, password = os.environ.get(USERNAME_ENV), os.environ.get(PASSWORD_ENV)
    if username and password:
        return username, password
    if sys.stdin is not None and sys.stdin.isatty():
        username = username or input("Spot username: ")
        password = password or getpass.getpass("Spot password: ")
        return username, password
    raise BackendError(f"no robot credentials: set {USERNAME_ENV} and {PASSWORD_ENV} in the environment "
                       "(or run interactively to be prompted); they are never taken from the command line")


def _seconds(value) -> float:
    """A protobuf Duration or Timestamp in seconds."""
    return value.seconds + value.nanos * 1e-9


def _stderr(msg: str) -> None:
    print(f"spot-backend: {msg}", file=sys.stderr, flush=True)


class SpotBackend(BackendBase):
    name = "real"

    def __init__(self, config=None, hostname: str | None = None, port: int | None = None, ca_path: str | None = None,
                 software_estop: bool = False, *, real: SpotBackendConfig | None = None, log=None,
                 take_control: bool = True):
        if not hostname:
            raise BackendError("the Spot backend needs a hostname (the robot's address, 127.0.0.1 for the emulator)")
        self.settings = getattr(config, "real", None) or real or SpotBackendConfig()
        problems = self.settings.validate()
        if problems:
            raise BackendError(f"invalid real-robot settings: real.{problems[0][0]}: {problems[0][1]}")
        self.hostname, self.port, self.ca_path = hostname, port, ca_path
        self.software_estop = bool(software_estop)
        self.take_control = bool(take_control)
        self._log = log or _stderr
        self.velodyne_port = int(os.environ.get(VELODYNE_PORT_ENV, self.settings.velodyne_port))
        self._sdk = self._robot = None
        self._clients: dict[str, object] = {}
        self._lease_keepalive = None
        self._estop_endpoint = None
        self._estop_keepalive = None
        self._receiver = None
        self._body_t_sensor = np.eye(4)
        self._body_t_sensor[2, 3] = self.settings.lidar_mount_z_m
        self._connected_at = None
        self._fallback_announced = False
        self._vlp16_announced = False
        self._stood = False
        self._closed = False
        self._link_lost = False
        self.close_steps: list[tuple[str, str]] = []   # (step, "ok" | "skipped: ..." | "failed: ...")

    # ---------------------------------------------------------------------------------------------- helpers
    def _fail(self, exc: BaseException, doing: str, stop: bool = True) -> BackendError:
        """Best-effort stop, then the BackendError to raise."""
        from spot_vapor.driver.spot_errors import describe, is_link_error

        if is_link_error(exc):
            self._link_lost = True
        elif stop and self._stood:
            try:
                self._stop_rpc()
            except Exception:
                pass
        return BackendError(describe(exc, doing))

    def _timeout(self) -> float:
        return self.settings.rpc_timeout_s

    def _skew_s(self) -> float:
        """Robot clock minus local clock (s), from the time-sync estimate."""
        skew = self._robot.time_sync.endpoint.clock_skew
        return _seconds(skew)

    # ---------------------------------------------------------------------------------------------- connect
    def connect(self) -> None:
        if self._robot is not None:
            return
        try:
            self._connect()
        except (BackendError, KeyboardInterrupt):
            self.close()   # the context manager's __exit__ does not run when __enter__ raises
            raise
        except Exception as exc:
            error = self._fail(exc, "connecting", stop=False)
            self.close()
            raise error from None

    def _connect(self) -> None:
        import bosdyn.client
        from bosdyn.client.estop import EstopClient, EstopEndpoint, EstopKeepAlive
        from bosdyn.client.lease import LeaseClient, LeaseKeepAlive
        from bosdyn.client.power import PowerClient
        from bosdyn.client.robot_command import RobotCommandClient
        from bosdyn.client.robot_state import RobotStateClient

        s = self.settings
        if self.ca_path is not None and not os.path.isfile(self.ca_path):
            raise BackendError(f"--ca {self.ca_path}: no such CA certificate file")
        self._sdk = bosdyn.client.create_standard_sdk(s.client_name, cert_resource_glob=self.ca_path)
        self._robot = robot = self._sdk.create_robot(self.hostname)
        if self.port:
            robot.update_secure_channel_port(int(self.port))
        username, password = read_credentials()
        # The SDK logs every request at DEBUG, the login request with its password: silence DEBUG for this call.
        previous_disable = logging.root.manager.disable
        logging.disable(max(previous_disable, logging.DEBUG))
        try:
            robot.authenticate(username, password, timeout=max(s.rpc_timeout_s, 3.0))
        finally:
            logging.disable(previous_disable)
            del username, password
        self._log(f"logged in to {self.hostname}" + (f":{self.port}" if self.port else ""))
        from bosdyn.client.time_sync import TimeSyncError

        try:
            robot.time_sync.wait_for_sync(timeout_sec=s.time_sync_timeout_s)
        except TimeSyncError as exc:
            raise BackendError(f"no time sync with the robot within {s.time_sync_timeout_s:.0f} s "
                               f"({type(exc).__name__}): commands cannot be given safe end times") from None
        self._log(f"time sync: robot clock is {self._skew_s():+.3f} s from ours")
        robot.sync_with_directory()
        self._clients = {
            "lease": robot.ensure_client(LeaseClient.default_service_name),
            "estop": robot.ensure_client(EstopClient.default_service_name),
            "power": robot.ensure_client(PowerClient.default_service_name),
            "state": robot.ensure_client(RobotStateClient.default_service_name),
            "command": robot.ensure_client(RobotCommandClient.default_service_name),
        }
        if not self.take_control:
            self._log("observing only: no lease, no E-Stop endpoint, no power commands")
            self._start_scans()
            self._connected_at = time.time()
            return
        estop_client = self._clients["estop"]
        if self.software_estop and len(estop_client.get_status(timeout=self._timeout()).endpoints):
            # Never replace an operator's E-Stop configuration (that would unregister, or even release, it).
            self._log("an operator E-Stop endpoint is registered: using it, not registering a software E-Stop")
            self.software_estop = False
        if self.software_estop:
            self._estop_endpoint = EstopEndpoint(estop_client, f"{s.client_name}-software-estop", s.estop_timeout_s)
            self._estop_endpoint.force_simple_setup()
            self._estop_keepalive = EstopKeepAlive(self._estop_endpoint, rpc_timeout_seconds=s.rpc_timeout_s)
            self._log(f"software E-Stop endpoint registered (motors cut after {s.estop_timeout_s:.0f} s of silence)")
        else:
            self._require_external_estop(estop_client)
        self._lease_keepalive = LeaseKeepAlive(self._clients["lease"], must_acquire=True, return_at_exit=False)
        self._log("body lease acquired")
        self._start_scans()
        self._connected_at = time.time()

    def _require_external_estop(self, estop_client) -> None:
        """Before powering on: an operator E-Stop endpoint is registered, every registered endpoint is checking in,
        and none asserts a stop. An endpoint that another client left registered and stopped checking in would cut
        the motors when its timeout runs out, seconds into the run: it is refused here, by name."""
        from bosdyn.api import estop_pb2

        status = estop_client.get_status(timeout=self._timeout())
        if not len(status.endpoints):
            raise BackendError("the robot has no E-Stop endpoint: an operator E-Stop (tablet or the SDK's estop "
                               "example) must run before spot-vapor may power the robot on; pass --software-estop "
                               "only where no operator E-Stop is possible (e.g. the emulator)")
        for item in status.endpoints:
            timeout = _seconds(item.endpoint.timeout)
            silent = _seconds(item.time_since_valid_response)
            if timeout > 0 and silent > SILENT_ESTOP_FRACTION * timeout:
                raise BackendError(
                    f"the E-Stop endpoint {item.endpoint.name!r} (role {item.endpoint.role}) has not checked in for "
                    f"{silent:.1f} s of its {timeout:.1f} s timeout: the robot would cut its motors when that runs "
                    "out. Restart that E-Stop (or deregister it from the client that registered it), then retry; "
                    "spot-vapor never replaces another client's E-Stop configuration")
        if status.stop_level != estop_pb2.ESTOP_LEVEL_NONE:
            raise BackendError("the robot is E-Stopped by its operator E-Stop: release it, then retry")

    def _start_scans(self) -> None:
        from spot_vapor.driver.vlp16_receiver import Vlp16Receiver

        bind = self.settings.velodyne_bind or ("127.0.0.1" if self.hostname in LOOPBACK_HOSTS else "0.0.0.0")
        try:
            self._receiver = Vlp16Receiver(self.velodyne_port, host=bind)
        except OSError as exc:
            self._log(f"WARNING: cannot listen for VLP-16 packets on {bind}:{self.velodyne_port} ({exc.strerror})")
            self._receiver = None
        try:
            pc_client = self._point_cloud_client()
            response = pc_client.get_point_cloud_from_sources([self.settings.point_cloud_source],
                                                              timeout=self._timeout())
            from bosdyn.client.frame_helpers import BODY_FRAME_NAME, get_a_tform_b

            source = response[0].point_cloud.source
            body_t_sensor = get_a_tform_b(source.transforms_snapshot, BODY_FRAME_NAME, source.frame_name_sensor)
            if body_t_sensor is not None:
                self._body_t_sensor = np.asarray(body_t_sensor.to_matrix(), dtype=np.float64)
        except Exception as exc:  # no point-cloud service: keep the configured mount
            self._log(f"point-cloud service unavailable ({type(exc).__name__}); LiDAR mount from settings")

    def _point_cloud_client(self):
        if "point_cloud" not in self._clients:
            # The directory lists it with type bosdyn.api.PointCloudService, for which the SDK has a client.
            self._clients["point_cloud"] = self._robot.ensure_client(self.settings.point_cloud_source)
        return self._clients["point_cloud"]

    # ---------------------------------------------------------------------------------------------- motion
    def stand(self) -> None:
        from bosdyn.client.robot_command import blocking_stand

        self._require_connected()
        self._require_control("stand")
        try:
            if not self.software_estop:
                self._require_external_estop(self._clients["estop"])
            self._robot.power_on(timeout_sec=20, update_frequency=5.0, timeout=self._timeout())
            self._log("motors on")
            blocking_stand(self._clients["command"], timeout_sec=15, update_frequency=5.0)
        except BackendError:
            raise
        except Exception as exc:
            raise self._fail(exc, "powering on and standing", stop=False) from None
        self._stood = True
        self._log("standing")

    @property
    def velocity_limits(self) -> tuple[float, float, float]:
        """(max |vx|, max |vy|, max |wz|) that send_velocity clamps a command to (real)."""
        s = self.settings
        return (s.max_vx, s.max_vy, s.max_wz)

    def send_velocity(self, vx: float, vy: float, wz: float, duration_s: float) -> None:
        from bosdyn.client.robot_command import RobotCommandBuilder

        self._require_connected()
        self._require_control("send velocity commands")
        s = self.settings
        if not all(math.isfinite(float(v)) for v in (vx, vy, wz, duration_s)):
            self.stop()
            raise BackendError(f"velocity command has a non-finite value: {(vx, vy, wz, duration_s)}")
        if duration_s > s.max_command_duration_s:
            raise BackendError(f"command duration {duration_s:.3f} s exceeds the maximum {s.max_command_duration_s:.3f} s"
                               " (real.max_command_duration_s): the robot must stop by itself if we die")
        if duration_s <= 0:
            self.stop()
            return
        vx = float(np.clip(vx, -s.max_vx, s.max_vx))
        vy = float(np.clip(vy, -s.max_vy, s.max_vy))
        wz = float(np.clip(wz, -s.max_wz, s.max_wz))
        command = RobotCommandBuilder.synchro_velocity_command(v_x=vx, v_y=vy, v_rot=wz)
        try:
            self._clients["command"].robot_command(command, end_time_secs=time.time() + duration_s,
                                                   timeout=self._timeout())
        except Exception as exc:
            raise self._fail(exc, "sending a velocity command") from None

    def _stop_rpc(self) -> None:
        from bosdyn.client.robot_command import RobotCommandBuilder

        self._clients["command"].robot_command(RobotCommandBuilder.stop_command(), timeout=self._timeout())

    def stop(self) -> None:
        if self._robot is None or not self._stood or self._link_lost or "command" not in self._clients:
            return
        try:
            self._stop_rpc()
        except Exception as exc:
            raise self._fail(exc, "stopping", stop=False) from None

    # ---------------------------------------------------------------------------------------------- sensing
    def read_state(self) -> RobotState:
        from spot_vapor.driver.spot_state import robot_state_to_hal

        self._require_connected()
        try:
            proto = self._clients["state"].get_robot_state(timeout=self._timeout())
        except Exception as exc:
            raise self._fail(exc, "reading the robot state") from None
        state = robot_state_to_hal(proto, -self._skew_s())
        if self._stood and (state.estopped or not state.powered):
            why = "an E-Stop is asserted" if state.estopped else "motor power is off"
            raise BackendError(f"the robot stopped under us: {why} (motors cut); spot-vapor stopped")
        return state

    def read_scan(self) -> Scan | None:
        self._require_connected()
        s = self.settings
        sweep = self._receiver.latest() if self._receiver is not None else None
        if sweep is not None:
            points, received, step = sweep
            scan = Scan(points=self._to_body(points), time_s=received, source="vlp16-udp", azimuth_step_deg=step)
            if not self._vlp16_announced:
                self._vlp16_announced = True
                self._log(f"LiDAR: VLP-16 packets on UDP port {self.velodyne_port} (xyz + intensity)")
        elif time.time() - self._connected_at < s.scan_wait_s:
            return None
        else:
            if not self._fallback_announced:
                self._fallback_announced = True
                self._log("WARNING: no VLP-16 packets on UDP port "
                          f"{self.velodyne_port} within {s.scan_wait_s:.1f} s: using the {s.point_cloud_source!r} "
                          "service, which has NO INTENSITY. The intensity cost map and the holonomic/non-holonomic "
                          "context switch are DEGRADED for this run")
            scan = self._service_scan()
        age = time.time() - scan.time_s
        if age > s.stale_scan_s:
            try:
                self.stop()
            except BackendError:
                pass
            raise BackendError(f"LiDAR data is stale: the newest scan ({scan.source}) is {age:.1f} s old "
                               f"(limit {s.stale_scan_s:.1f} s); spot-vapor stopped")
        return scan

    def _to_body(self, points: np.ndarray) -> np.ndarray:
        """(N, 4) sensor-frame points -> body frame, float32 as Scan promises (the transform in float64). Another
        dtype would also make perception's kernels compile a second signature at the first scan, for seconds."""
        out = np.asarray(points, dtype=np.float64).copy()
        m = self._body_t_sensor
        out[:, :3] = out[:, :3] @ m[:3, :3].T + m[:3, 3]
        return out.astype(np.float32)

    def _service_scan(self) -> Scan:
        from spot_vapor.driver.spot_state import cloud_to_body_points

        try:
            response = self._point_cloud_client().get_point_cloud_from_sources([self.settings.point_cloud_source],
                                                                               timeout=self._timeout())
        except Exception as exc:
            raise self._fail(exc, "reading the point cloud") from None
        cloud = response[0].point_cloud
        stamp = _seconds(cloud.source.acquisition_time)
        return Scan(points=cloud_to_body_points(cloud), time_s=stamp - self._skew_s(), source="point-cloud-service")

    # ---------------------------------------------------------------------------------------------- time
    def now(self) -> float:
        return time.time()

    def sleep(self, duration_s: float) -> None:
        if duration_s > 0:
            time.sleep(duration_s)

    def _require_control(self, what: str) -> None:
        if not self.take_control:
            raise BackendError(f"cannot {what}: this backend only observes (take_control=False, holds no lease)")

    def _require_connected(self) -> None:
        if self._robot is None or self._closed or self._connected_at is None:
            raise BackendError("the Spot backend is not connected: call connect() (or use it as a context manager)")

    # ---------------------------------------------------------------------------------------------- close
    def _step(self, name: str, fn, needs_link: bool = True) -> None:
        """Run one close step, bounded in time. Local steps (needs_link=False) join SDK threads that may sit in an
        RPC to a dead robot (default SDK deadline 30 s): they run in a helper thread and are abandoned after
        LOCAL_STEP_TIMEOUT_S (the threads are daemons and end with the process)."""
        from spot_vapor.driver.spot_errors import describe, is_link_error

        if needs_link and self._link_lost:
            self.close_steps.append((name, "skipped: robot unreachable"))
            return
        try:
            if needs_link:
                fn()
            else:
                errors: list[BaseException] = []

                def target():
                    try:
                        fn()
                    except BaseException as exc:  # reported below
                        errors.append(exc)

                helper = threading.Thread(target=target, name=f"close-{name}", daemon=True)
                helper.start()
                helper.join(LOCAL_STEP_TIMEOUT_S)
                if helper.is_alive():
                    self.close_steps.append((name, f"abandoned after {LOCAL_STEP_TIMEOUT_S:.0f} s"))
                    self._log(f"while closing: {name} did not finish in {LOCAL_STEP_TIMEOUT_S:.0f} s; abandoned")
                    return
                if errors:
                    raise errors[0]
            self.close_steps.append((name, "ok"))
        except Exception as exc:
            if is_link_error(exc):
                self._link_lost = True
            self.close_steps.append((name, f"failed: {describe(exc, name)}"))
            self._log(f"while closing: {name} failed: {describe(exc, name)}")

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        robot = self._robot
        if robot is None:
            return
        from bosdyn.client.robot_command import blocking_sit

        timeout = self._timeout()
        if self._stood:
            self._step("stop", self._stop_rpc)
            self._step("sit", lambda: blocking_sit(self._clients["command"], timeout_sec=5, update_frequency=5.0))
            self._step("safe power off", lambda: robot.power_off(cut_immediately=False, timeout_sec=10,
                                                                 update_frequency=5.0, timeout=timeout))
        if self._lease_keepalive is not None:
            keepalive = self._lease_keepalive
            self._step("end lease keep-alive", keepalive.shutdown, needs_link=False)
            self._step("return lease", lambda: self._clients["lease"].return_lease(
                keepalive.lease_wallet.get_lease(), timeout=timeout))
        if self._estop_keepalive is not None:
            self._step("end E-Stop keep-alive", self._estop_keepalive.shutdown, needs_link=False)
            self._step("deregister E-Stop endpoint", lambda: self._estop_endpoint.client.deregister(
                self._estop_endpoint._config_id, self._estop_endpoint, timeout=timeout))
        # Not robot.time_sync: that property STARTS the time-sync thread when there is none.
        thread = getattr(robot, "_time_sync_thread", None)
        if thread is not None:
            self._step("stop time sync", thread.stop, needs_link=False)
        if self._receiver is not None:
            self._step("stop VLP-16 receiver", self._receiver.close, needs_link=False)
        self._step("close channels", robot.shutdown, needs_link=False)
        done = [name for name, result in self.close_steps if result == "ok"]
        not_done = [name for name, result in self.close_steps if result != "ok"]
        self._log("closed: " + (", ".join(done) or "nothing to undo") +
                  (f" (not done: {', '.join(not_done)})" if not_done else ""))
