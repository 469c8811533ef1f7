"""Spot as a URDF built from primitives, with Spot's real kinematics, masses and SDK joint names and limits.

``write_urdf(path)`` regenerates the shipped file ``spot_vapor/sim/assets/spot.urdf`` (``urdf_path()``);
``python -m spot_vapor.sim.spot_model`` does that. ``leg_ik`` / ``leg_fk`` are the analytic leg kinematics the
gait uses (hip-x about the body x axis, then a planar hip-y / knee chain).

Geometry (body frame x forward, y left, z up; metres):
    hip-x joints at (+-0.29785, +-0.055, 0); hip-y 0.110945 m further out along y; upper leg to the knee at
    (0.025, 0, -0.3205); lower leg 0.3365 m to the centre of a 0.036 m-radius foot. Body 0.85 x 0.24 x 0.18 m.
    Mass 32.5 kg in all: body 20.5 kg, per leg hip 1.0 + upper 1.5 + lower 0.5 kg.
Joint signs follow the SDK: hy > 0 swings the knee backwards, kn < 0 bends the knee (knee points backwards).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from spot_vapor.core.types import JOINT_NAMES, LEGS

ASSET_DIR = Path(__file__).resolve().parent / "assets"

HIP_X_OFFSET = 0.29785
HIP_Y_OFFSET = 0.055
HIP_Y_OUT = 0.110945
KNEE_OFFSET = (0.025, -0.3205)      # (x, z) of the knee in the upper-leg frame
LOWER_LEG = 0.3365
FOOT_RADIUS = 0.036
BODY_SIZE = (0.85, 0.24, 0.18)
BODY_MASS = 20.5
HIP_MASS, UPPER_MASS, LOWER_MASS = 1.0, 1.5, 0.5
TOTAL_MASS = BODY_MASS + 4 * (HIP_MASS + UPPER_MASS + LOWER_MASS)  # 32.5 kg

# SDK limits: (lower, upper) rad and max effort N·m per joint kind.
JOINT_LIMITS = {"hx": (-0.785398, 0.785398), "hy": (-0.898845, 2.29511), "kn": (-2.7929, -0.247563)}
JOINT_EFFORT = {"hx": 45.0, "hy": 45.0, "kn": 115.0}
JOINT_VELOCITY = {"hx": 12.0, "hy": 12.0, "kn": 12.0}

_L1 = math.hypot(*KNEE_OFFSET)
_DELTA = math.atan2(KNEE_OFFSET[0], -KNEE_OFFSET[1])   # forward tilt of the hip-y -> knee segment


def leg_signs(leg: str) -> tuple[float, float]:
    """(sx, sy): +1 for front / left legs, -1 for hind / right legs."""
    return (1.0 if leg[0] == "f" else -1.0), (1.0 if leg[1] == "l" else -1.0)


def hip_x_position(leg: str) -> np.ndarray:
    """(3,) body-frame position of the leg's hip-x joint."""
    sx, sy = leg_signs(leg)
    return np.array([sx * HIP_X_OFFSET, sy * HIP_Y_OFFSET, 0.0])


def leg_fk(leg: str, q: np.ndarray) -> np.ndarray:
    """(3,) foot-centre position relative to the hip-x joint for joint angles q = (hx, hy, kn)."""
    hx, hy, kn = q
    _, sy = leg_signs(leg)
    b1, b2 = hy - _DELTA, hy + kn
    x = -_L1 * math.sin(b1) - LOWER_LEG * math.sin(b2)
    z = -_L1 * math.cos(b1) - LOWER_LEG * math.cos(b2)
    y = sy * HIP_Y_OUT
    # rotate (0, y, z) about x by hx
    return np.array([x, y * math.cos(hx) - z * math.sin(hx), y * math.sin(hx) + z * math.cos(hx)])


_LIMITS_HX_HY_KN = tuple(JOINT_LIMITS[kind] for kind in ("hx", "hy", "kn"))


def leg_ik(leg: str, foot: np.ndarray) -> np.ndarray:
    """Joint angles (hx, hy, kn) that put the foot centre at ``foot`` (relative to the hip-x joint), clamped
    to the reachable workspace and the joint limits."""
    px, py, pz = float(foot[0]), float(foot[1]), float(foot[2])
    _, sy = leg_signs(leg)
    d = sy * HIP_Y_OUT
    r = max(math.hypot(py, pz), abs(d) + 1e-6)
    phi = math.atan2(pz, py)
    # py cos(a) + pz sin(a) = d  <=>  r cos(a - phi) = d; take the branch with the foot below the hip.
    a = math.acos(max(-1.0, min(1.0, d / r)))
    best = None
    for cand in (phi + a, phi - a):
        cand = (cand + math.pi) % (2 * math.pi) - math.pi
        zc = -py * math.sin(cand) + pz * math.cos(cand)
        if best is None or zc < best[1]:
            best = (cand, zc)
    hx, zp = best
    # planar 2-link: u = L1 e(b1) + L2 e(b2), e(b) = (sin b, cos b), target u = (-x, -z')
    ux, uz = -px, -zp
    dist = min(max(math.hypot(ux, uz), abs(_L1 - LOWER_LEG) + 1e-4), _L1 + LOWER_LEG - 1e-4)
    c = (dist * dist - _L1 * _L1 - LOWER_LEG * LOWER_LEG) / (2 * _L1 * LOWER_LEG)
    gamma = -math.acos(max(-1.0, min(1.0, c)))
    b1 = math.atan2(ux, uz) - math.atan2(LOWER_LEG * math.sin(gamma), _L1 + LOWER_LEG * math.cos(gamma))
    hy, kn = b1 + _DELTA, gamma - _DELTA
    return np.array([min(max(q, lo), hi) for q, (lo, hi) in zip((hx, hy, kn), _LIMITS_HX_HY_KN)])


def _inertia_box(m, sx, sy, sz):
    return (m * (sy * sy + sz * sz) / 12, m * (sx * sx + sz * sz) / 12, m * (sx * sx + sy * sy) / 12)


def _link(name, mass, inertia, com, visuals, collisions):
    ixx, iyy, izz = inertia
    body = [f'  <link name="{name}">',
            f'    <inertial><origin xyz="{com[0]:.5f} {com[1]:.5f} {com[2]:.5f}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx:.6f}" ixy="0" ixz="0" iyy="{iyy:.6f}" iyz="0" izz="{izz:.6f}"/></inertial>']
    for xyz, geom in visuals:
        body.append(f'    <visual><origin xyz="{xyz}"/><geometry>{geom}</geometry>'
                    f'<material name="yellow"><color rgba="0.95 0.8 0.1 1"/></material></visual>')
    for xyz, geom in collisions:
        body.append(f'    <collision><origin xyz="{xyz}"/><geometry>{geom}</geometry></collision>')
    body.append("  </link>")
    return "\n".join(body)


def _joint(name, parent, child, xyz, axis, kind):
    lo, hi = JOINT_LIMITS[kind]
    return (f'  <joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz[0]:.6f} {xyz[1]:.6f} {xyz[2]:.6f}"/><axis xyz="{axis}"/>'
            f'<limit lower="{lo}" upper="{hi}" effort="{JOINT_EFFORT[kind]}" velocity="{JOINT_VELOCITY[kind]}"/>'
            f'</joint>')


def urdf_text() -> str:
    """The Spot URDF. Link order (= pybullet joint index order) follows JOINT_NAMES: fl.hx, fl.hy, fl.kn, fr.hx..."""
    bx, by, bz = BODY_SIZE
    parts = ['<?xml version="1.0"?>', '<robot name="spot">']
    box = f'<box size="{bx} {by} {bz}"/>'
    parts.append(_link("body", BODY_MASS, _inertia_box(BODY_MASS, bx, by, bz), (0, 0, 0),
                       [("0 0 0", box)], [("0 0 0", box)]))
    ux, uz = KNEE_OFFSET
    for leg in LEGS:
        sx, sy = leg_signs(leg)
        hip = f"{leg}.hip"
        upper = f"{leg}.uleg"
        lower = f"{leg}.lleg"
        hip_geom = '<cylinder radius="0.05" length="0.08"/>'
        parts.append(_link(hip, HIP_MASS, _inertia_box(HIP_MASS, 0.1, 0.1, 0.08), (0, sy * 0.05, 0),
                           [(f"0 {sy * 0.06:.4f} 0", '<sphere radius="0.05"/>')], []))
        up_len = math.hypot(ux, uz)
        up_geom = f'<box size="0.06 0.06 {up_len - 0.02:.4f}"/>'
        up_xyz = f"{ux / 2:.4f} 0 {uz / 2:.4f}"
        parts.append(_link(upper, UPPER_MASS, _inertia_box(UPPER_MASS, 0.06, 0.06, up_len), (ux / 2, 0, uz / 2),
                           [(up_xyz, up_geom)], [(up_xyz, up_geom)]))
        low_geom = f'<cylinder radius="0.02" length="{LOWER_LEG - 0.04:.4f}"/>'
        foot_geom = f'<sphere radius="{FOOT_RADIUS}"/>'
        low_xyz = f"0 0 {-(LOWER_LEG - 0.04) / 2 - 0.01:.4f}"
        foot_xyz = f"0 0 {-LOWER_LEG}"
        parts.append(_link(lower, LOWER_MASS, _inertia_box(LOWER_MASS, 0.04, 0.04, LOWER_LEG),
                           (0, 0, -LOWER_LEG * 0.6), [(low_xyz, low_geom), (foot_xyz, foot_geom)],
                           [(low_xyz, low_geom), (foot_xyz, foot_geom)]))
        parts.append(_joint(f"{leg}.hx", "body", hip, hip_x_position(leg), "1 0 0", "hx"))
        parts.append(_joint(f"{leg}.hy", hip, upper, (0, sy * HIP_Y_OUT, 0), "0 1 0", "hy"))
        parts.append(_joint(f"{leg}.kn", upper, lower, (ux, 0, uz), "0 1 0", "kn"))
    parts.append("</robot>")
    return "\n".join(parts) + "\n"


def urdf_path() -> Path:
    """The shipped URDF (package data)."""
    return ASSET_DIR / "spot.urdf"


def write_urdf(path: Path | None = None) -> Path:
    path = Path(path) if path is not None else urdf_path()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(urdf_text())
    tmp.replace(path)
    return path


assert len(JOINT_NAMES) == 12

if __name__ == "__main__":
    print(write_urdf())
