"""The emulated robot: the state behind every Spot API service of the emulator.

``EmulatedRobot(sim, ...)`` wraps an object with the SimBackend methods (connect, stand, send_velocity, read_state,
read_scan, stop, sleep, close; spot_vapor/driver/sim_backend.py) and owns what a Spot's body controller owns:
motor power, standing, the body lease, the E-Stop system, the active velocity command and its end time, the robot
clock. A physics thread steps the simulator in REAL time (sim.sleep(dt) per wall dt), so the SDK client's
wall-clock command end times mean on the emulator what they mean on a robot.

Robot clock: ``robot_time() = time.time() + clock_offset_s``. Every robot timestamp the services write uses it; a
client must time-sync to command correctly.

All mutable state is guarded by ``self.lock`` (one RLock): gRPC handlers run on a thread pool, the physics and the
LiDAR sender on threads of their own, and pybullet is not thread-safe.

Besides velocity commands the body controller carries out SE2 trajectories (a tracking controller stepped with the
physics, emulator/motion.py), body offsets and their trajectories (the simulator's body servo), stances and
self-right; it integrates the battery and the odometry metrics. Poses: odom is the simulator's world frame (its
odometry is perfect) and vision is the same frame.

``events`` is what the emulator saw, in order (robot time, text), for tests and the log: "power on", "stand",
"velocity ...", "sit", "safe power off", "lease returned", "estop endpoint deregistered", "time sync" ...
"""

from __future__ import annotations

import itertools
import math
import secrets
import threading
import time
from dataclasses import dataclass, field

from spot_vapor.sim.body_pose import BodyOffset, quaternion_to_zxy
from spot_vapor.config.sim import LocomotionConfig
from spot_vapor.emulator.faults import FaultSchedule
from spot_vapor.emulator.motion import Battery, BodyTrajectory, MotionLimits, Se2Goal, track

BODY_RESOURCE = "body"
TABLET_CLIENT = "tablet (emulated takeover)"


@dataclass
class EstopEndpointState:
    unique_id: str
    name: str
    role: str
    timeout_s: float
    cut_power_timeout_s: float
    external: bool = False            # the emulator's own stand-in for an operator's E-Stop
    level: int = 1                    # estop_pb2 stop level: 1 CUT, 2 SETTLE_THEN_CUT, 4 NONE
    challenge: int = 0
    last_valid_checkin: float = 0.0   # robot time
    registered: bool = False


@dataclass
class CommandRecord:
    kind: str                         # "stand", "sit", "velocity", "stop", "safe_power_off", "se2_trajectory",
                                      # "stance", "selfright"
    issued: float                     # robot time
    end_time: float | None = None     # robot time (velocity, trajectory, stance)
    goal: Se2Goal | None = None       # se2_trajectory: the goal and its feedback
    stance_ok: bool = True            # stance: the feet were within reach


@dataclass
class VelocityHold:
    """The active velocity command: (vx, vy, wz) in odom (``world``) or in the body frame, until end_time."""

    vx: float
    vy: float
    wz: float
    end_time: float
    world: bool


@dataclass
class LeaseState:
    epoch: str = field(default_factory=lambda: secrets.token_hex(8))
    sequence: int = 0
    owner: str = ""                   # client name; "" when nobody holds it
    last_retain: float = 0.0


class EmulatedRobot:
    def __init__(self, sim, *, clock_offset_s: float = 0.0, faults=(), external_estop: bool = False,
                 max_command_duration_s: float = 5.0, physics_dt_s: float = 0.02, lease_stale_s: float = 10.0,
                 locomotion: LocomotionConfig | None = None, log=None):
        self.sim = sim
        self.lock = threading.RLock()
        self.clock_offset_s = float(clock_offset_s)
        self.faults = FaultSchedule(faults)
        self.max_command_duration_s = max_command_duration_s
        self.physics_dt_s = physics_dt_s
        self.lease_stale_s = lease_stale_s
        self._log = log
        self.events: list[tuple[float, str]] = []
        self.motors_on = False
        self.standing = False
        self.hardware_estop = False       # the fault "estop" without an external endpoint: the robot's own button
        self.lease = LeaseState()
        self.estop_config_id = secrets.token_hex(4)
        self.estop_endpoints: dict[str, EstopEndpointState] = {}
        self._ids = itertools.count(1)
        self.commands: dict[int, CommandRecord] = {}
        self.velocity_end_time: float | None = None
        self.velocity_hold: VelocityHold | None = None
        self.active_command_id = 0        # the newest command: the mobility commands before it are overridden
        self.se2_goal: Se2Goal | None = None
        self.body_trajectory: BodyTrajectory | None = None
        loco = locomotion or LocomotionConfig()
        self.limits = MotionLimits(loco.max_vx, loco.max_vy, loco.max_wz, loco.max_linear_accel,
                                   loco.max_angular_accel)
        self.battery = Battery()
        self.run_id = secrets.token_hex(4)  # new every run: time-sync clock identifiers carry it
        self.last_scan = None             # the Scan the point-cloud service and the VLP-16 sender serve
        self.last_scan_robot_time = 0.0   # robot time at which last_scan came out of the simulator
        self.scan_frozen = False
        self.dropped = False
        self.closing = False              # set by the server on shutdown: releases held ("dropped") RPCs
        self.tokens: set[str] = set()
        self.served_since: float | None = None
        self.powered_since: float | None = None
        if external_estop:
            ep = EstopEndpointState(unique_id=secrets.token_hex(4), name="emulated-operator-estop",
                                    role="PDB_rooted", timeout_s=3600.0, cut_power_timeout_s=3601.0,
                                    external=True, level=4, registered=True)
            ep.last_valid_checkin = self.robot_time()
            self.estop_endpoints[ep.unique_id] = ep
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # ---- clock and log -------------------------------------------------------------------------------------
    def robot_time(self) -> float:
        return time.time() + self.clock_offset_s

    def elapsed(self) -> float:
        """Seconds since the motors were first powered on (fault times count from there, so that a fault lands at
        the same point of a session however long the client took to start); -1 before."""
        return -1.0 if self.powered_since is None else time.time() - self.powered_since

    def event(self, text: str) -> None:
        with self.lock:
            self.events.append((self.robot_time(), text))
        if self._log:
            self._log(text)

    def new_id(self) -> int:
        return next(self._ids)

    # ---- physics thread -------------------------------------------------------------------------------------
    def start(self) -> None:
        self.sim.connect()
        with self.lock:
            self.last_scan = self.sim.read_scan()
            self.last_scan_robot_time = self.robot_time()
        self.served_since = time.time()
        self._thread = threading.Thread(target=self._physics, name="emulator-physics", daemon=True)
        self._thread.start()

    def _physics(self) -> None:
        # Keep sim time locked to wall time: each tick advances the simulator by the wall time that passed. When the
        # simulator is slower than real time the robot moves in slow motion rather than in bursts (lag is dropped).
        wall0, sim0 = time.monotonic(), self.sim.now()
        while not self._stop.wait(self.physics_dt_s):
            with self.lock:
                self._apply_faults()
                self._check_estop_timeouts()
                target = sim0 + (time.monotonic() - wall0)
                lag = target - self.sim.now()
                if lag > 0.25:
                    sim0 -= lag - 0.25
                    target -= lag - 0.25
                if target > self.sim.now():
                    self.sim.sleep(target - self.sim.now())
                # The end time is a robot-clock (wall) deadline: enforce it here too, so that a simulator running
                # slower than real time never stretches a command beyond it.
                if self.velocity_end_time is not None and self.robot_time() >= self.velocity_end_time:
                    self.velocity_end_time = None
                    self.velocity_hold = None
                    self.sim.stop()
                self._control(self.physics_dt_s)
                if not self.scan_frozen:
                    scan = self.sim.read_scan()
                    if scan is not None and (self.last_scan is None or scan.time_s != self.last_scan.time_s):
                        self.last_scan = scan
                        self.last_scan_robot_time = self.robot_time()

    def close(self) -> None:
        self.closing = True
        self._stop.set()
        if self._thread:
            self._thread.join(timeout=5.0)
        with self.lock:
            try:
                self.sim.close()
            except Exception:
                pass

    # ---- faults -------------------------------------------------------------------------------------------------
    def _apply_faults(self) -> None:
        if self.powered_since is None:
            return
        for fault in self.faults.due(self.elapsed()):
            if fault.kind == "lease-takeover":
                self.lease.sequence += 1
                self.lease.owner = TABLET_CLIENT
                self._halt()
                self.event(f"fault: lease taken over by {TABLET_CLIENT!r} (sequence {self.lease.sequence})")
            elif fault.kind == "estop":
                externals = [e for e in self.estop_endpoints.values() if e.external]
                if externals:
                    for e in externals:
                        e.level = 1
                else:
                    self.hardware_estop = True
                self.event("fault: E-Stop pressed")
            elif fault.kind == "drop":
                self.dropped = True
                self.event("fault: link dropped (no RPC is answered from now on)")
            elif fault.kind == "stale-scan":
                self.scan_frozen = True
                self.event("fault: LiDAR data frozen")

    # ---- E-Stop ---------------------------------------------------------------------------------------------------
    def stop_level(self) -> int:
        """The system's stop level: the most severe of the endpoints'; CUT when no endpoint is registered."""
        active = [e for e in self.estop_endpoints.values() if e.registered]
        if self.hardware_estop or not active:
            return 1
        return min(e.level for e in active)

    def _check_estop_timeouts(self) -> None:
        now = self.robot_time()
        for e in self.estop_endpoints.values():
            if e.registered and not e.external and e.level == 4 and now - e.last_valid_checkin > e.timeout_s:
                e.level = 1
                self.event(f"E-Stop endpoint {e.name!r} silent for {now - e.last_valid_checkin:.1f} s: CUT")
        if self.motors_on and self.stop_level() != 4:
            self.cut_motors("E-Stop")

    def cut_motors(self, why: str) -> None:
        with self.lock:
            self._halt()
            self.motors_on = False
            self.standing = False
            self.event(f"motors cut ({why})")

    # ---- motion ---------------------------------------------------------------------------------------------------
    def _halt(self) -> None:
        self.velocity_end_time = None
        self.velocity_hold = None
        self.se2_goal = None
        self.sim.stop()

    # ---- poses and the controller tick -------------------------------------------------------------------------
    def body_pose(self):
        """((x, y, z), (qx, qy, qz, qw)) of the body in odom."""
        with self.lock:
            return self.sim.body_pose()

    def footprint(self) -> tuple[float, float, float]:
        """Planar (x, y, yaw) of the footprint in odom: the body pose less the applied body offset."""
        with self.lock:
            (x, y, _), quat = self.sim.body_pose()
            off = self.sim.applied_body_offset()
        yaw = quaternion_to_zxy(quat)[0] - off.yaw
        c, s = math.cos(yaw), math.sin(yaw)
        return x - (c * off.x - s * off.y), y - (s * off.x + c * off.y), yaw

    def _control(self, dt: float) -> None:
        """Every physics tick (lock held): body trajectory, SE2 tracking, world-frame velocity, battery."""
        now = self.robot_time()
        if self.body_trajectory is not None:
            self.sim.set_body_offset(self.body_trajectory.offset_at(now))
            if self.body_trajectory.done(now):
                self.body_trajectory = None
        state = self.sim.read_state()
        fp = None
        if self.se2_goal is not None and self.standing:
            fp = self.footprint()
            vx, vy, wz = track(self.se2_goal, fp, (state.vx, state.vy, state.wz), now, self.limits)
            if vx or vy or wz:
                self.sim.send_velocity(vx, vy, wz, 0.2)
            else:
                self.sim.stop()
            if self.se2_goal.timed_out:
                self.se2_goal = None
        hold = self.velocity_hold
        if hold is not None and self.standing and now < hold.end_time:
            self.sim.send_velocity(*self._in_footprint(hold, fp), min(hold.end_time - now,
                                                                      self.max_command_duration_s))
        fp = fp or self.footprint()
        self.battery.step(dt, state.battery_current_a, state.battery_voltage_v, fp,
                          math.hypot(state.vx, state.vy), self.motors_on)

    def _in_footprint(self, hold: VelocityHold, fp=None) -> tuple[float, float, float]:
        """A held velocity in the simulator's command frame (the footprint's)."""
        if hold.world:
            yaw = (fp or self.footprint())[2]
        else:
            yaw = -self.sim.applied_body_offset().yaw       # body -> footprint
        c, s = math.cos(yaw), math.sin(yaw)
        return c * hold.vx + s * hold.vy, -s * hold.vx + c * hold.vy, hold.wz

    def power_on(self) -> str | None:
        """None on success, else the reason (E-Stopped)."""
        with self.lock:
            if self.stop_level() != 4:
                return "estopped"
            if not self.motors_on:
                self.motors_on = True
                if self.powered_since is None:
                    self.powered_since = time.time()
                self.event("power on")
            return None

    def power_off(self, safe: bool) -> None:
        with self.lock:
            self._halt()
            self.standing = False
            if self.motors_on:
                self.motors_on = False
                self.event("safe power off" if safe else "power off")

    def stand(self, body: BodyTrajectory | None = None) -> None:
        """Stand (stopping any motion), the body following ``body`` (None: the nominal pose)."""
        with self.lock:
            self._halt()
            if not self.standing:
                self.sim.stand()
                self.standing = True
            self._set_body(body)
            self.event("stand" if body is None else "stand with body offset")

    def body_settled(self) -> bool:
        """The body has reached the offset it was given (no body trajectory running)."""
        with self.lock:
            return self.body_trajectory is None and self.sim.body_offset.settled(1e-3)

    def _set_body(self, body: BodyTrajectory | None) -> None:
        self.body_trajectory = body
        self.sim.set_body_offset(BodyOffset() if body is None else body.offset_at(self.robot_time()))

    def _ensure_standing(self, why: str) -> None:
        if not self.standing:       # a sitting Spot stands up to walk
            self.sim.stand()
            self.standing = True
            self.event(f"stand (for {why})")

    def sit(self) -> None:
        with self.lock:
            self._halt()
            self._set_body(None)
            self.standing = False
            self.event("sit")

    def se2_trajectory(self, goal: Se2Goal, body: BodyTrajectory | None = None) -> None:
        with self.lock:
            self._ensure_standing("a trajectory command")
            self._halt()
            self._set_body(body)
            self.se2_goal = goal
            x, y, yaw = goal.final
            self.event(f"trajectory to {x:.2f} {y:.2f} {yaw:.2f} by {goal.end_time - self.robot_time():.1f} s")

    def stance(self, feet_xy: dict[str, tuple[float, float]], body: BodyTrajectory | None = None) -> None:
        """Step the feet to ``feet_xy`` (footprint frame)."""
        with self.lock:
            self._ensure_standing("a stance command")
            self._halt()
            self._set_body(body)
            self.sim.set_stance(feet_xy)
            self.event("stance")

    def stop(self) -> None:
        with self.lock:
            self._halt()
            self.event("stop")

    def velocity(self, vx: float, vy: float, wz: float, end_time: float, world: bool = False,
                 body: BodyTrajectory | None = None) -> None:
        """Honour a velocity until ``end_time`` (robot time), in odom (``world``) or the body frame; the caller
        checked expiry and distance. A body-frame velocity with the body at its nominal yaw goes to the simulator
        once; any other is re-expressed in the footprint frame every physics tick."""
        with self.lock:
            self._ensure_standing("a velocity command")
            self.se2_goal = None
            self._set_body(body)
            duration = end_time - self.robot_time()
            self.velocity_end_time = end_time
            hold = VelocityHold(vx, vy, wz, end_time, world)
            static = not world and body is None and self.sim.applied_body_offset().yaw == 0.0
            self.velocity_hold = None if static else hold
            self.sim.send_velocity(*(hold.vx, hold.vy, hold.wz) if static else self._in_footprint(hold),
                                   max(duration, 0.0))
            self.events.append((self.robot_time(), f"velocity {vx:.2f} {vy:.2f} {wz:.2f} for {duration:.2f} s"
                                                   + (" in odom" if world else "")))

    # ---- lease ------------------------------------------------------------------------------------------------------
    def lease_check(self, epoch: str, sequence0: int) -> str:
        """'ok', 'older', 'wrong_epoch' or 'unmanaged' for a request's body lease (root sequence number)."""
        with self.lock:
            if not self.lease.owner:
                return "older" if sequence0 <= self.lease.sequence else "unmanaged"
            if epoch != self.lease.epoch:
                return "wrong_epoch"
            if sequence0 < self.lease.sequence:
                return "older"
            if sequence0 > self.lease.sequence:
                return "unmanaged"
            self.lease.last_retain = self.robot_time()
            return "ok"
