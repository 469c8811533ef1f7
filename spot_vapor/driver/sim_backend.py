"""The simulator behind the HAL: a PyBullet Spot in a World, with the Spot SDK's command semantics.

``SimBackend(world, config=None, seed=0, gui=False)``. ``connect()`` builds the scene and places the robot, standing,
at ``world.start``; ``stand()`` powers it and lets it settle; ``send_velocity`` holds a body-frame command for
``duration_s`` (at most ``sim.locomotion.max_command_duration_s``) after which the robot stops by itself; ``sleep(dt)``
steps physics at ``sim.physics_hz`` and produces a LiDAR scan every 1/``sim.lidar.rate_hz`` s; ``now()`` is sim time.

For the Spot API emulator: ``set_body_offset`` holds the body at an offset from its footprint (height, roll, pitch,
yaw, x/y: sim/body_pose.py) through the base drive and the legs, ``set_stance`` steps the feet to new places,
``body_pose`` is the body's 3-D pose, and with ``visuals=True`` the scene has visual shapes for ``render_camera``
(a pinhole camera through PyBullet's TinyRenderer). None of them changes a run that does not call them.

Odometry is the world frame (the simulator's odometry is perfect). Determinism: fixed time step, no wall clock,
fixed body creation order, all noise from ``numpy.random.Generator`` seeded by ``seed`` -> same world + seed gives
bit-identical trajectories.
"""

from __future__ import annotations

import math
import time
from collections import defaultdict

import numpy as np
import pybullet as p

from spot_vapor.driver.base import BackendBase
from spot_vapor.core.types import LEGS, NUM_JOINTS, BackendError, RobotState, Scan
from spot_vapor.sim import spot_model
from spot_vapor.sim.body_pose import BodyOffset, BodyOffsetServo
from spot_vapor.sim.collision_groups import ROBOT, STATIC, VEGETATION
from spot_vapor.config.sim import SimConfig
from spot_vapor.sim.locomotion import BaseDrive, TrotGait, VelocityCommand
from spot_vapor.sim.power import PowerModel
from spot_vapor.sim.scene import build_static_scene
from spot_vapor.sim.world import World

FOOT_LINKS = (2, 5, 8, 11)           # lower-leg links (the foot sphere is part of them), LEGS order
COLLISION_DEBOUNCE_S = 0.5           # contact with the same solid within this time is the same collision
STAND_SETTLE_S = 0.5
CONTROL_HZ = 120.0                   # rate of the locomotion controller and of the readings


def expand_plants(world: World):
    """world.objects plus the plants of its patches (sim/world.expand_world once it exists)."""
    from spot_vapor.sim import world as world_module

    expand = getattr(world_module, "expand_world", None)
    return list(expand(world)) if expand is not None else list(world.objects)


class SimBackend(BackendBase):
    name = "sim"

    def __init__(self, world: World, config: SimConfig | None = None, seed: int = 0, gui: bool = False,
                 plants=None, visuals: bool = False):
        self.world = world
        self.config = config if config is not None else SimConfig()
        problems = self.config.validate()
        if problems:
            raise BackendError(f"invalid sim config: sim.{problems[0][0]}: {problems[0][1]}")
        self.seed = int(seed)
        self.gui = bool(gui)
        self.visuals = bool(visuals) or self.gui   # visual shapes for camera images (render_camera)
        self.plants = list(plants) if plants is not None else expand_plants(world)
        self.dt = 1.0 / self.config.physics_hz
        self.control_every = max(1, int(round(self.config.physics_hz / CONTROL_HZ)))
        self.client = -1
        self.robot = -1
        self.scene = None
        self.vegetation = None
        self.lidar = None
        self._steps = 0
        self._connected = False
        self._standing = False
        self._latest_scan: Scan | None = None
        self._next_scan_time = 0.0
        self.collisions_total: dict[str, int] = defaultdict(int)
        self._solid_last_touch: dict[int, float] = {}
        self._solid_now: str | None = None
        self._foot_contact = np.zeros(4, dtype=bool)
        self._foot_force = np.zeros(4)
        self._joint_q = np.zeros(NUM_JOINTS)
        self._joint_qd = np.zeros(NUM_JOINTS)
        self._joint_tau = np.zeros(NUM_JOINTS)
        self._pose = (0.0, 0.0, 0.0)
        self._body_vel = np.zeros(3)
        self._current_a = self.config.power.idle_current_a
        # Wall-clock profile (s) for `spot-vapor bench sim`; never feeds back into the simulation.
        self.timing = {"physics_s": 0.0, "controller_s": 0.0, "lidar_s": 0.0, "lidar_scans": 0, "steps": 0}

    # ------------------------------------------------------------------ lifecycle
    def connect(self) -> None:
        if self._connected:
            return
        rng_root = np.random.SeedSequence(self.seed)
        lidar_seed, veg_seed = rng_root.spawn(2)
        self.client = p.connect(p.GUI if self.gui else p.DIRECT)
        if self.client < 0:
            raise BackendError("could not start the PyBullet physics server")
        c = self.client
        p.resetSimulation(physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setPhysicsEngineParameter(fixedTimeStep=self.dt, numSubSteps=0, numSolverIterations=10,
                                    deterministicOverlappingPairs=1, physicsClientId=c)
        if self.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=c)
        self.scene = build_static_scene(c, self.world, self.plants, gui=self.visuals)
        self._load_robot()
        from spot_vapor.sim.vegetation import VegetationField

        self.vegetation = VegetationField(c, self.robot, self.plants, self.scene, self.config.vegetation,
                                          np.random.default_rng(veg_seed), gui=self.visuals)
        self.vegetation.update_activation(self.world.start.x, self.world.start.y, self.world.start.yaw)
        from spot_vapor.sim.lidar import Lidar
        from spot_vapor.sim.lidar_occupancy import OccupancyGrid
        from spot_vapor.sim.ray_prisms import PrismSet

        self.lidar = Lidar(c, self.config.lidar, np.random.default_rng(lidar_seed))
        # Rays that can only meet the ground are computed, not cast; the scan is the same (docs/lidar.md).
        self.lidar.set_occupancy(OccupancyGrid.from_plants(self.plants, self.config.vegetation), self.scene.ground)
        # Every ray-visible body besides the ground is an upright prism mesh: rays are answered in numpy
        # (sim/ray_prisms.py), the same as Bullet's; the cull above serves the sweeps it cannot answer.
        self.lidar.set_prisms(PrismSet(self.scene.prisms), self.scene.ground)
        self.command = VelocityCommand(self.config.locomotion)
        self.body_offset = BodyOffsetServo()
        self._last_setpoint = np.zeros(3)
        self.power = PowerModel(self.config.power)
        self._connected = True
        self._refresh_state()

    def _load_robot(self) -> None:
        c = self.client
        drive_cfg = self.config.drive
        start = self.world.start
        quat = p.getQuaternionFromEuler([0, 0, start.yaw])
        # No self-collision: the legs cannot reach each other in a trot, and it saves contact pairs.
        self.robot = p.loadURDF(str(spot_model.urdf_path()), [start.x, start.y, drive_cfg.stand_height_m], quat,
                                physicsClientId=c)
        for link in range(-1, NUM_JOINTS):
            p.setCollisionFilterGroupMask(self.robot, link, ROBOT, STATIC | VEGETATION, physicsClientId=c)
            p.changeDynamics(self.robot, link, lateralFriction=0.9, physicsClientId=c)
        self.drive = BaseDrive(c, self.robot, drive_cfg)
        self.drive.reset(start.x, start.y, start.yaw)
        self.gait = TrotGait(c, self.robot, self.config.gait, drive_cfg.stand_height_m)
        for j, q in enumerate(self.gait.stand_pose()):
            p.resetJointState(self.robot, j, float(q), physicsClientId=c)
        self.gait.apply(self.gait.stand_pose())

    def stand(self) -> None:
        self._require_connected()
        self._standing = True
        self.command.clear()
        self.sleep(STAND_SETTLE_S)

    def stop(self) -> None:
        if self._connected:
            self.command.clear()

    def close(self) -> None:
        if self._connected:
            self.command.clear()
            try:
                p.disconnect(physicsClientId=self.client)
            except p.error:
                pass
            self._connected = False
            self._standing = False

    def _require_connected(self) -> None:
        if not self._connected:
            raise BackendError("the simulator is not connected: call connect() (or use the backend as a context manager)")

    # ------------------------------------------------------------------ commands
    def send_velocity(self, vx: float, vy: float, wz: float, duration_s: float) -> None:
        self._require_connected()
        if not self._standing:
            raise BackendError("the robot is not standing: call stand() before sending velocity commands")
        values = (vx, vy, wz, duration_s)
        if not all(math.isfinite(float(v)) for v in values):
            raise BackendError(f"velocity command has a non-finite value: {values}")
        limit = self.config.locomotion.max_command_duration_s
        if duration_s > limit:
            raise BackendError(f"command duration {duration_s:.3f} s exceeds the maximum {limit:.3f} s "
                               "(sim.locomotion.max_command_duration_s)")
        if duration_s <= 0:
            self.command.clear()
            return
        self.command.set(float(vx), float(vy), float(wz), float(duration_s), self.now())

    @property
    def velocity_limits(self) -> tuple[float, float, float]:
        """(max |vx|, max |vy|, max |wz|) that send_velocity clamps a command to (sim.locomotion)."""
        c = self.config.locomotion
        return (c.max_vx, c.max_vy, c.max_wz)

    # ------------------------------------------------------------------ time
    def now(self) -> float:
        return self._steps * self.dt

    def sleep(self, duration_s: float) -> None:
        self._require_connected()
        end_step = int(math.floor((self.now() + max(0.0, float(duration_s))) / self.dt + 1e-6))
        while self._steps < end_step:
            self._step_once()

    def _step_once(self) -> None:
        """One physics step; the controller (drive target, gait, vegetation, readings, power) runs every
        ``control_every`` steps (120 Hz): it is most of the Python cost of a step."""
        c = self.client
        timing = self.timing
        t_start = time.perf_counter()
        if self._steps % self.control_every == 0:
            dt = self.dt * self.control_every
            t = self.now()
            setpoint = self.command.step(t, dt)
            speed = math.hypot(self._body_vel[0], self._body_vel[1])
            offset = self.body_offset.step(dt)
            offset = None if offset.is_zero() else offset
            self.drive.step(self._pose, speed, self._body_vel[2], setpoint, dt, offset)
            self.gait.step(self._body_vel, setpoint, dt, offset)
            self.vegetation.before_step(t, self._pose, self._body_vel)
        self.vegetation.apply_tether_forces()
        t_physics = time.perf_counter()
        p.stepSimulation(physicsClientId=c)
        t_after = time.perf_counter()
        self._steps += 1
        if self._steps % self.control_every == 0:
            dt = self.dt * self.control_every
            self._refresh_state()
            contacts = p.getContactPoints(bodyA=self.robot, physicsClientId=c)
            self._process_contacts(contacts)
            self.vegetation.after_step(self.now(), contacts, self._pose, self._body_vel, self.command.setpoint, dt)
            self._current_a = self.power.step(self._joint_tau, self._joint_qd, self._push_power(),
                                              self.gait.amplitude, self._accel_power(dt), dt)
        t_end = time.perf_counter()
        timing["physics_s"] += t_after - t_physics
        timing["controller_s"] += (t_physics - t_start) + (t_end - t_after)
        timing["steps"] += 1
        if self.lidar is not None and self.now() >= self._next_scan_time - 1e-9:
            self._scan()
            timing["lidar_s"] += time.perf_counter() - t_end
            timing["lidar_scans"] += 1

    def _accel_power(self, dt: float) -> float:
        """M |a_cmd| (|v| + 0.3 m/s) from the setpoint's change over the last controller tick (sim/power.py)."""
        setpoint = self.command.setpoint
        previous = self._last_setpoint
        self._last_setpoint = setpoint.copy()
        accel = math.hypot(setpoint[0] - previous[0], setpoint[1] - previous[1]) / dt
        accel += 0.4 * abs(setpoint[2] - previous[2]) / dt          # yaw, with a 0.4 m lever
        speed = math.hypot(self._body_vel[0], self._body_vel[1]) + 0.4 * abs(self._body_vel[2])
        return spot_model.TOTAL_MASS * accel * (speed + 0.3)

    def _push_power(self) -> float:
        """|F_drive| |v_cmd| + |tau_drive| |wz_cmd| (see sim/power.py). The slider constraint reports 5 rows:
        2 linear (N) and 3 angular (N·m), in its own frame."""
        rows = self.drive.applied_wrench()
        setpoint = self.command.setpoint
        return float(math.hypot(rows[0], rows[1]) * math.hypot(setpoint[0], setpoint[1])
                     + np.linalg.norm(rows[2:5]) * abs(setpoint[2]))

    def _scan(self) -> None:
        pos, quat = p.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)
        self._latest_scan = self.lidar.scan(pos, quat, self.scene_reflectivity, self.now())
        self._next_scan_time += 1.0 / self.config.lidar.rate_hz

    def scene_reflectivity(self, uid: int, link: int) -> float:
        return self.scene.reflectivity_of(uid, link)

    # ------------------------------------------------------------------ state
    def _refresh_state(self) -> None:
        c = self.client
        pos, quat = p.getBasePositionAndOrientation(self.robot, physicsClientId=c)
        lin, ang = p.getBaseVelocity(self.robot, physicsClientId=c)
        yaw = p.getEulerFromQuaternion(quat)[2]
        self._pose = (pos[0], pos[1], yaw)
        self._height = pos[2]
        self._world_velocity = (np.asarray(lin), np.asarray(ang))
        cy, sy = math.cos(yaw), math.sin(yaw)
        self._body_vel = np.array([cy * lin[0] + sy * lin[1], -sy * lin[0] + cy * lin[1], ang[2]])
        states = p.getJointStates(self.robot, range(NUM_JOINTS), physicsClientId=c)
        self._joint_q = np.array([s[0] for s in states])
        self._joint_qd = np.array([s[1] for s in states])
        self._joint_tau = np.array([s[3] for s in states])

    def _process_contacts(self, contacts) -> None:
        t = self.now()
        ground = self.scene.ground
        solids = self.scene.solids
        foot_force = np.zeros(4)
        solid_now = None
        for cp in contacts:
            other, link = cp[2], cp[3]
            if other == ground:
                if link in FOOT_LINKS:
                    foot_force[FOOT_LINKS.index(link)] += cp[9]
            elif other in solids:
                kind = solids[other]
                solid_now = kind
                last = self._solid_last_touch.get(other)
                if last is None or t - last > COLLISION_DEBOUNCE_S:
                    self.collisions_total[kind] += 1
                self._solid_last_touch[other] = t
        self._foot_force = foot_force
        self._foot_contact = foot_force > 1.0
        self._solid_now = solid_now

    # ------------------------------------------------------------------ body pose, stance, cameras (emulator)
    def set_body_offset(self, offset: BodyOffset) -> None:
        """Hold the body at ``offset`` from its footprint (sim/body_pose.py); reached at the servo's rates."""
        self._require_connected()
        self.body_offset.set(offset)

    def applied_body_offset(self) -> BodyOffset:
        return self.body_offset.applied

    def body_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """World position and (x, y, z, w) orientation of the body, as the physics has it now."""
        self._require_connected()
        return p.getBasePositionAndOrientation(self.robot, physicsClientId=self.client)

    def set_stance(self, feet_xy: dict[str, tuple[float, float]]) -> None:
        """Step the feet to ``feet_xy`` (leg -> (x, y) in the footprint frame, metres)."""
        self._require_connected()
        self.gait.set_stance(feet_xy)

    def stance_settled(self) -> bool:
        return self.gait.stance_settled()

    def render_camera(self, position, orientation_xyzw, width: int, height: int, fov_y_deg: float,
                      near_m: float, far_m: float) -> tuple[np.ndarray, np.ndarray]:
        """Render a pinhole camera at a world pose (optical axis +z, image x right, image y down) with PyBullet's
        TinyRenderer. Returns (rgb uint8 (h, w, 3), depth float32 (h, w): metres along the optical axis, inf
        where nothing is within ``far_m``). Needs ``visuals=True`` to see more than the robot and the ground."""
        self._require_connected()
        r = np.asarray(p.getMatrixFromQuaternion(orientation_xyzw)).reshape(3, 3)
        eye = np.asarray(position, dtype=float)
        view = p.computeViewMatrix(eye.tolist(), (eye + r[:, 2]).tolist(), (-r[:, 1]).tolist())
        proj = p.computeProjectionMatrixFOV(fov_y_deg, width / height, near_m, far_m)
        _, _, rgba, zbuf, _ = p.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER,
                                               flags=p.ER_NO_SEGMENTATION_MASK, physicsClientId=self.client)
        rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
        zbuf = np.asarray(zbuf, dtype=np.float64).reshape(height, width)
        depth = far_m * near_m / (far_m - (far_m - near_m) * zbuf)
        depth[zbuf >= 1.0 - 1e-7] = np.inf
        return rgb, depth.astype(np.float32)

    def pose_world(self) -> tuple[float, float, float]:
        """Sim-only: true world pose (x, y, yaw)."""
        return self._pose

    def read_state(self) -> RobotState:
        self._require_connected()
        x, y, yaw = self._pose
        return RobotState(
            time_s=self.now(), x=x, y=y, yaw=yaw,
            vx=float(self._body_vel[0]), vy=float(self._body_vel[1]), wz=float(self._body_vel[2]),
            joint_position=self._joint_q.copy(), joint_velocity=self._joint_qd.copy(),
            joint_load=self._joint_tau.copy(), foot_contact=self._foot_contact.copy(),
            battery_current_a=float(self._current_a), battery_voltage_v=float(self.config.power.voltage_v),
            powered=self._standing, estopped=False, solid_contact=self._solid_now,
            extras={"foot_force": self._foot_force.copy(), "collisions_total": dict(self.collisions_total),
                    "body_height_m": float(self._height),
                    "vegetation_contacts": self.vegetation.contact_counts() if self.vegetation else {},
                    "tethers": self.vegetation.tether_count() if self.vegetation else 0},
        )

    def read_scan(self) -> Scan | None:
        self._require_connected()
        return self._latest_scan
