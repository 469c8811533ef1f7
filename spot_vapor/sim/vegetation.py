"""Vegetation proxies: spring-jointed stalks near the robot, static ray-only meshes for the LiDAR, tethering vines.

Every pliable plant is made of stalks: a grass or vine stem is one stalk; a bush is a cluster of branch stalks
laid on a sunflower spiral inside its radius (deterministic, no random draw). A stalk is a multibody: a fixed base on
the ground, a spherical joint held upright by a position motor with a torque limit, and the stem on a prismatic
joint along its length held extended by a weak motor (it telescopes when trodden on or pushed end-on, so a bent
stalk never acts as a rigid strut). Below its torque limit the stalk is rigid; above it, it yields (bends) and
springs back when released. That one number separates the behaviours (sim.vegetation.*_torque_nm): grass yields
easily (the robot passes, a little slower), bush branches hardly (many in contact at once exceed the drive's
power-limited push: slow push-through, or a stall), trees are static solids and never yield. Dynamic stalks
collide only with the robot (VEGETATION group, mask ROBOT).

Only vegetation the robot can touch is dynamic (pybullet costs ~10 us per step per multibody, even asleep):
stalks within ``active_radius_m`` of the robot's footprint are created as dynamic stalks and removed again beyond
it (+0.3 m hysteresis), checked every 25 ms, in stalk order (deterministic). What the LiDAR sees is the vegetation as
it stands: one static triangle mesh per type and reflectivity in RAY_ONLY (collides with nothing, rays see it);
dynamic stalks are invisible to rays, so nothing is seen twice (bending near the robot is not seen). A bush is
seen as its foliage: one prism of the bush's radius and height.

Vines entangle: when a vine stalk touches a leg, a tether forms between the touching point of the leg and the
world point where it touched. A tether is a horizontal stick-slip spring (applied as an external force every
physics step; a constraint would also hold the leg up or down): it pulls the leg point back towards its anchor
with stiffness ``tether_stiffness_n_per_m`` up to a holding force ``tether_force_n * exp(tether_wrap_gain *
theta)`` — the capstan equation, theta being how far the body has turned since the tether formed, i.e. how often
the vine is wound round the leg — and beyond it slips (the anchor is dragged along). It snaps when it has slipped
``tether_snap_stretch_m + tether_wrap_slack_m * theta`` in all (wound vine has to unwind before it tears).
Straight or sideways motion drags fresh tethers at a low force until they snap (the robot gets out); turning
winds them, their hold grows exponentially, the drive can no longer turn the body and nothing slips far enough to
snap: the robot is trapped. Winding counts only while the legs step for a turn (commanded yaw rate); stepping
straight or sideways without turning unwinds at ``tether_unwind_rad_per_s`` (the trot's lifted feet slide the
loops off), so a trapped robot can work itself free by walking straight or sideways for a few seconds — and
turning again winds it back. A snapped vine stem is torn and never tethers again.

Bush branches snag legs the same way, with a weaker grip of their own (``bush_snag_*``; ``Grip``): a fresh snag
holds only 10 N and slips off after 3 cm, so a straight or sideways push drags snags off as it goes (slow
push-through, set by the branches' bending torque); while the legs step for a turn the snags wind (capstan gain
5 per radian, up to 500 N) and the drive's yaw authority is soon used up: turning inside a bush entraps. A branch
that slipped off is not torn: it springs back and can snag again after ``bush_snag_regrab_s``. The snags pull on
the legs, so bush entanglement shows in the joint loads (perception's S_p). Stick-slip snags (the pull dropping
to 30 % after each slip) and springier branches (1500 N/m) were tried: they slowed straight pushes by a third and
did not raise S_p.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass

import numpy as np
import pybullet as p

from spot_vapor.sim.collision_groups import RAY_ONLY, ROBOT, STATIC, VEGETATION
from spot_vapor.config.sim import VegetationConfig
from spot_vapor.sim.ray_prisms import prism_of_mesh
from spot_vapor.sim.scene import PLANT_COLORS, Scene, merge_meshes, prism_mesh, static_mesh_body
from spot_vapor.sim.world import Plant

PLIABLE = ("grass", "bush", "vine")
LEG_LINKS = frozenset(range(12))     # every leg link may be entangled
GOLDEN_ANGLE = math.pi * (3.0 - math.sqrt(5.0))
FOOTPRINT_HALF = (0.55, 0.25)        # m, half length / half width of the robot's footprint, legs included
ACTIVATION_EVERY_STEPS = 3          # controller ticks (25 ms at 120 Hz): the robot moves < 3 cm between checks
STEP_TURN_RAD_S = 0.1               # the legs step for a turn above this commanded yaw rate ...
STEP_TRANSLATE_M_S = 0.1            # ... and for a straight / sideways walk above this commanded speed
HEIGHT_QUANTUM_M = 0.05              # stalk shapes are shared between stalks of (nearly) equal size


@dataclass(frozen=True)
class Stalk:
    """One stalk: world position of its foot, height, collision radius, yield torque, type, reflectivity."""

    type: str
    x: float
    y: float
    height: float
    radius: float
    torque: float
    reflectivity: float
    mass: float
    axial_force: float   # N the stalk withstands along its length before it telescopes (is trampled)
    clear_z: float = 0.0  # m above the ground where its collision shape starts


def stalks_of(plant: Plant, config: VegetationConfig) -> list[Stalk]:
    """The stalks one pliable plant is made of."""
    if plant.type == "bush":
        area = math.pi * plant.radius ** 2
        count = int(min(max(round(config.bush_branches_per_m2 * area), 3), 30))
        out = []
        for k in range(count):
            rr = plant.radius * 0.85 * math.sqrt((k + 0.5) / count)
            a = k * GOLDEN_ANGLE
            h = plant.height * (1.0 - 0.3 * rr / max(plant.radius, 1e-6))
            out.append(Stalk("bush", plant.x + rr * math.cos(a), plant.y + rr * math.sin(a), h,
                             config.bush_branch_radius_m, config.bush_torque_nm, plant.reflectivity, 0.4,
                             config.bush_axial_force_n, config.bush_clear_base_m))
        return out
    grass = plant.type == "grass"
    torque = config.grass_torque_nm if grass else config.vine_torque_nm
    axial = config.grass_axial_force_n if grass else config.vine_axial_force_n
    radius = max(plant.radius, config.stem_min_radius_m)
    return [Stalk(plant.type, plant.x, plant.y, plant.height, radius, torque, plant.reflectivity, 0.05, axial)]


@dataclass(frozen=True)
class Grip:
    """How a tether of one plant type holds (see the module docstring): fresh hold force (N), capstan gain per
    radian of wrap, hold cap (N), slip before it snaps (m) plus slack per radian of wrap (m/rad)."""

    force_n: float
    wrap_gain: float
    max_force_n: float
    snap_m: float
    wrap_slack_m: float


def grips_of(config: VegetationConfig) -> dict[str, Grip]:
    """Tethering plant types and their grips: vines wrap legs strongly, bush branches snag them weakly."""
    return {
        "vine": Grip(config.tether_force_n, config.tether_wrap_gain, config.tether_max_force_n,
                     config.tether_snap_stretch_m, config.tether_wrap_slack_m),
        "bush": Grip(config.bush_snag_force_n, config.bush_snag_wrap_gain, config.bush_snag_max_force_n,
                     config.bush_snag_snap_m, config.bush_snag_wrap_slack_m),
    }


@dataclass
class Tether:
    stalk_index: int
    link: int
    local_point: tuple[float, float, float]   # on the robot link, link frame
    anchor: np.ndarray                        # world point (2,), horizontal
    grip: Grip | None = None                  # how it holds (by the stalk's type)
    wrap: float = 0.0                         # body turn since formation (rad)
    slipped: float = 0.0                      # total slip (m)
    hold_force: float = 0.0                   # current holding force (N)


class VegetationField:
    """All pliable vegetation of a scene. Per controller tick: ``before_step`` (activation) and ``after_step``
    (contacts, tethers); per physics step: ``apply_tether_forces``."""

    def __init__(self, client: int, robot: int, plants, scene: Scene, config: VegetationConfig,
                 rng: np.random.Generator, gui: bool = False):
        self.client, self.robot, self.scene, self.config, self.gui = client, robot, scene, config, gui
        self.rng = rng   # the vegetation's own random stream (seeded by the backend); the model draws nothing yet
        self.plants = [plant for plant in plants if plant.type in PLIABLE]
        self.stalks = [s for plant in self.plants for s in stalks_of(plant, config)]
        self.xy = np.array([(s.x, s.y) for s in self.stalks], dtype=float).reshape(-1, 2)
        self.mesh_bodies = self._build_static_meshes()
        self.active: dict[int, int] = {}              # stalk index -> uid, while dynamic
        self.stalk_type: dict[int, str] = {}          # active stalk uid -> type
        self.uid_index: dict[int, int] = {}           # active stalk uid -> stalk index
        self.torn: set[int] = set()                   # stalk indices of snapped vines
        self.released: dict[int, float] = {}          # bush branch index -> sim time it slipped off a leg
        self.grips = grips_of(config)
        self.tethers: list[Tether] = []
        self._contacts_now: dict[str, int] = {}
        self._shape_cache: dict[tuple[int, int], int] = {}
        self._last_yaw: float | None = None
        self._steps = 0

    # ------------------------------------------------------------------ static meshes
    def _build_static_meshes(self) -> list[int]:
        """One static ray-only triangle mesh per (type, reflectivity): what the LiDAR sees of the vegetation.

        Few triangles, since they set the LiDAR's cost (rays through these meshes cost ~2x rays over bare ground):
        a stem is a 4-sided prism without bottom, a bush one 10-sided prism round its branches (its foliage)."""
        groups: dict[tuple[str, float], list] = defaultdict(list)
        for plant in self.plants:
            if plant.type == "bush":
                mesh = prism_mesh(plant.radius, plant.height, 10, center=(plant.x, plant.y), bottom=False)
            else:
                radius = max(plant.radius, self.config.stem_min_radius_m)
                mesh = prism_mesh(radius, plant.height, 4, center=(plant.x, plant.y), bottom=False)
            groups[(plant.type, plant.reflectivity)].append(mesh)
        bodies = []
        for (kind, refl) in sorted(groups):
            verts, tris = merge_meshes(groups[(kind, refl)])
            uid = static_mesh_body(self.client, verts, tris, RAY_ONLY, STATIC, PLANT_COLORS.get(kind), self.gui)
            self.scene.reflectivity[uid] = refl
            self.scene.prisms.extend(prism_of_mesh(v, bottom=False, body=uid) for v, _ in groups[(kind, refl)])
            bodies.append(uid)
        return bodies

    # ------------------------------------------------------------------ activation
    def update_activation(self, x: float, y: float, yaw: float = 0.0) -> None:
        """Stalks within ``active_radius_m`` of the robot's footprint (a 1.1 x 0.5 m rectangle round the body
        centre, legs included) become dynamic; beyond 0.3 m more they are removed."""
        if len(self.xy) == 0:
            return
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = self.xy[:, 0] - x, self.xy[:, 1] - y
        ex = np.maximum(np.abs(c * dx + s * dy) - FOOTPRINT_HALF[0], 0.0)
        ey = np.maximum(np.abs(-s * dx + c * dy) - FOOTPRINT_HALF[1], 0.0)
        d2 = ex * ex + ey * ey
        r_on = self.config.active_radius_m
        r_off = r_on + 0.3
        for i in [i for i in self.active if d2[i] > r_off * r_off]:
            self._deactivate(i)
        for i in np.nonzero(d2 < r_on * r_on)[0].tolist():   # ascending index: deterministic creation order
            if i not in self.active:
                self._activate(i)

    def _shape(self, stalk: Stalk) -> int:
        """Collision shape of a stalk: a 6-sided convex prism from ``stalk.clear_z`` up to its height. Bush
        branches leave their base clear: a foot striking a stalk next to its pivot meets a lever of centimetres
        and hence an almost rigid post, which is not what pushing into foliage is like."""
        key = (int(round(stalk.radius * 1000)), int(round(stalk.height / HEIGHT_QUANTUM_M)),
               int(round(stalk.clear_z * 100)))
        shape = self._shape_cache.get(key)
        if shape is None:
            h = max(key[1] * HEIGHT_QUANTUM_M, HEIGHT_QUANTUM_M)
            z0 = min(stalk.clear_z, 0.8 * h)
            verts, _ = prism_mesh(stalk.radius, h - z0, 6, z0=z0)
            shape = p.createCollisionShape(p.GEOM_MESH, vertices=verts.tolist(), physicsClientId=self.client)
            self._shape_cache[key] = shape
        return shape

    def _activate(self, i: int) -> None:
        c = self.client
        s = self.stalks[i]
        visual = -1
        if self.gui:
            visual = p.createVisualShape(p.GEOM_CYLINDER, radius=s.radius, length=s.height,
                                         visualFramePosition=[0, 0, s.height / 2],
                                         rgbaColor=PLANT_COLORS.get(s.type), physicsClientId=c)
        # link 0: spherical joint at the foot (bending); link 1: prismatic along the stalk (telescoping), so a
        # stalk pushed along its length gives way (trampled) instead of acting as a rigid strut.
        uid = p.createMultiBody(
            baseMass=0.0, baseCollisionShapeIndex=-1, baseVisualShapeIndex=-1, basePosition=[s.x, s.y, 0.0],
            linkMasses=[0.01, s.mass], linkCollisionShapeIndices=[-1, self._shape(s)],
            linkVisualShapeIndices=[-1, visual], linkPositions=[[0, 0, 0], [0, 0, 0]],
            linkOrientations=[[0, 0, 0, 1]] * 2, linkInertialFramePositions=[[0, 0, 0], [0, 0, s.height / 2]],
            linkInertialFrameOrientations=[[0, 0, 0, 1]] * 2, linkParentIndices=[0, 1],
            linkJointTypes=[p.JOINT_SPHERICAL, p.JOINT_PRISMATIC], linkJointAxis=[[0, 0, 1], [0, 0, 1]],
            physicsClientId=c)
        p.changeDynamics(uid, 0, localInertiaDiagonal=[1e-4, 1e-4, 1e-4], physicsClientId=c)
        p.changeDynamics(uid, 1, linearDamping=0.5, angularDamping=0.5, lateralFriction=self.config.stalk_friction,
                         jointLowerLimit=-0.9 * s.height, jointUpperLimit=0.0,
                         activationState=p.ACTIVATION_STATE_ENABLE_SLEEPING, physicsClientId=c)
        # Dynamic stalks collide with the robot only and are not seen by rays (the static mesh is).
        p.setCollisionFilterGroupMask(uid, 1, VEGETATION, ROBOT, physicsClientId=c)
        p.setJointMotorControlMultiDof(uid, 0, p.POSITION_CONTROL, targetPosition=[0, 0, 0, 1],
                                       targetVelocity=[0, 0, 0], positionGain=0.2, velocityGain=1.0,
                                       force=[s.torque] * 3, physicsClientId=c)
        p.setJointMotorControl2(uid, 1, p.POSITION_CONTROL, targetPosition=0.0, force=s.axial_force,
                                positionGain=0.2, velocityGain=1.0, physicsClientId=c)
        self.active[i] = uid
        self.stalk_type[uid] = s.type
        self.uid_index[uid] = i

    def _deactivate(self, i: int) -> None:
        uid = self.active.pop(i)
        p.removeBody(uid, physicsClientId=self.client)
        self.stalk_type.pop(uid, None)
        self.uid_index.pop(uid, None)
        # a tether is robot-to-world: it outlives the stalk body

    # ------------------------------------------------------------------ stepping
    def before_step(self, now_s: float, pose, body_vel) -> None:
        if self._steps % ACTIVATION_EVERY_STEPS == 0:
            self.update_activation(pose[0], pose[1], pose[2])
        self._steps += 1

    def after_step(self, now_s: float, contacts, pose, body_vel, setpoint=(0.0, 0.0, 0.0), dt: float = 0.0) -> None:
        """Contacts of the last step: count them, make vine tethers; wind / unwind / snap the tethers.

        ``setpoint``: the locomotion setpoint (vx, vy, wz) the legs step for; ``dt``: time since the last call."""
        yaw = pose[2]
        dyaw = 0.0 if self._last_yaw is None else abs((yaw - self._last_yaw + math.pi) % (2 * math.pi) - math.pi)
        self._last_yaw = yaw
        counts: dict[str, set] = defaultdict(set)
        for cp in contacts:
            uid = cp[2]
            kind = self.stalk_type.get(uid)
            if kind is None:
                continue
            counts[kind].add(uid)
            if kind in self.grips and cp[3] in LEG_LINKS:
                self._maybe_tether(uid, cp[3], cp[5], kind, now_s)
        self._contacts_now = {k: len(v) for k, v in counts.items()}
        turning = abs(setpoint[2]) > STEP_TURN_RAD_S
        translating = math.hypot(setpoint[0], setpoint[1]) > STEP_TRANSLATE_M_S
        unwind = self.config.tether_unwind_rad_per_s * dt if (translating and not turning) else 0.0
        self._update_tethers(dyaw if turning else 0.0, unwind, now_s)

    def _maybe_tether(self, uid: int, link: int, world_point, kind: str = "vine", now_s: float = 0.0) -> None:
        index = self.uid_index[uid]
        if len(self.tethers) >= self.config.max_tethers or index in self.torn:
            return
        if any(t.stalk_index == index for t in self.tethers):
            return
        # A bush branch that slipped off a leg springs back and can snag again, but not at once: the leg that
        # tore free has moved on (re-snagging every tick would make a straight push a continuous drag).
        released = self.released.get(index)
        if released is not None and now_s - released < self.config.bush_snag_regrab_s:
            return
        state = p.getLinkState(self.robot, link, computeForwardKinematics=1, physicsClientId=self.client)
        inv_pos, inv_quat = p.invertTransform(state[4], state[5])
        local, _ = p.multiplyTransforms(inv_pos, inv_quat, world_point, [0, 0, 0, 1])
        grip = self.grips[kind]
        self.tethers.append(Tether(index, link, tuple(local), np.array(world_point[:2], dtype=float), grip,
                                   hold_force=grip.force_n))

    def _update_tethers(self, wind: float, unwind: float, now_s: float = 0.0) -> None:
        """Per controller tick: wind or unwind (capstan hold force) and snap."""
        for t in list(self.tethers):
            g = t.grip
            t.wrap = max(0.0, t.wrap + wind - unwind)
            if t.slipped > g.snap_m + g.wrap_slack_m * t.wrap:
                if self.stalks[t.stalk_index].type == "bush":
                    self.released[t.stalk_index] = now_s    # a branch slips off; a vine stem tears
                    self._snap(t, tear=False)
                else:
                    self._snap(t, tear=True)
                continue
            t.hold_force = min(g.force_n * math.exp(g.wrap_gain * t.wrap), g.max_force_n)

    def apply_tether_forces(self) -> None:
        """Per physics step (external forces last one step): spring + damper towards the anchor, slipping beyond
        the hold force."""
        if not self.tethers:
            return
        c = self.client
        k = self.config.tether_stiffness_n_per_m
        damping = 2.0 * math.sqrt(k * 1.0)   # ~critical for a 1 kg effective leg mass
        for t in self.tethers:
            state = p.getLinkState(self.robot, t.link, computeLinkVelocity=1, computeForwardKinematics=1,
                                   physicsClientId=c)
            point, _ = p.multiplyTransforms(state[4], state[5], t.local_point, [0, 0, 0, 1])
            dx, dy = point[0] - t.anchor[0], point[1] - t.anchor[1]
            stretch = math.hypot(dx, dy)
            limit_stretch = t.hold_force / k
            if stretch > limit_stretch:
                slip = stretch - limit_stretch
                t.anchor[0] += dx * slip / stretch
                t.anchor[1] += dy * slip / stretch
                t.slipped += slip
                dx, dy = point[0] - t.anchor[0], point[1] - t.anchor[1]
            vel = state[6]   # world linear velocity of the link frame: close enough to the point's
            fx = -k * dx - damping * vel[0]
            fy = -k * dy - damping * vel[1]
            norm = math.hypot(fx, fy)
            if norm > t.hold_force:
                fx, fy = fx * t.hold_force / norm, fy * t.hold_force / norm
            p.applyExternalForce(self.robot, t.link, [fx, fy, 0.0], point, p.WORLD_FRAME, physicsClientId=c)

    def _snap(self, tether: Tether, tear: bool) -> None:
        self.tethers.remove(tether)
        if tear:
            self.torn.add(tether.stalk_index)

    # ------------------------------------------------------------------ readings
    def contact_counts(self) -> dict[str, int]:
        """Number of stalks of each type touching the robot after the last step."""
        return dict(self._contacts_now)

    def tether_count(self) -> int:
        return len(self.tethers)

    def active_stalk_count(self) -> int:
        return len(self.active)
