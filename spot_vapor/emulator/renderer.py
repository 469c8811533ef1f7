"""Camera images rendered in a process of their own, so that rendering never stalls the emulator.

PyBullet holds the GIL (and the emulator's robot lock would be held) for the whole of a TinyRenderer render: tens
of milliseconds at 320 x 240, during which neither the physics thread nor any RPC of the emulator would run. So
``RenderWorker(world, sim_config, seed)`` starts a child process that builds the same world with visual shapes (the
same static scene and vegetation meshes, the same robot model) and renders there. Each request carries the robot's
pose and joint angles from the simulator, which the child copies onto its robot before rendering; the dynamic
vegetation stalks near the robot (physics-only bodies) are not mirrored, their static meshes are.

``render(body_pose, joint_positions, position, orientation_xyzw, width, height, fov_y_deg, near_m, far_m)`` returns
what ``SimBackend.render_camera`` returns, (rgb, depth); calls are serialised. The child starts building at
construction and the first render waits for it.
"""

from __future__ import annotations

import multiprocessing
import threading


def _serve(conn, world, sim_config, seed) -> None:
    import pybullet as p

    from spot_vapor.driver.sim_backend import SimBackend

    sim = SimBackend(world, sim_config, seed=seed, visuals=True)
    sim.connect()
    while True:
        message = conn.recv()
        if message is None:
            break
        (position, orientation), joints, camera = message
        p.resetBasePositionAndOrientation(sim.robot, position, orientation, physicsClientId=sim.client)
        for j, q in enumerate(joints):
            p.resetJointState(sim.robot, j, float(q), physicsClientId=sim.client)
        conn.send(sim.render_camera(*camera))
    sim.close()


class RenderError(RuntimeError):
    """The render process is gone (it died, or the emulator is stopping)."""


class RenderWorker:
    def __init__(self, world, sim_config, seed: int):
        ctx = multiprocessing.get_context("spawn")
        self._conn, child = ctx.Pipe()
        self._process = ctx.Process(target=_serve, args=(child, world, sim_config, seed), name="emulator-render",
                                    daemon=True)
        self._process.start()
        child.close()
        self._lock = threading.Lock()

    def render(self, body_pose, joint_positions, position, orientation_xyzw, width: int, height: int,
               fov_y_deg: float, near_m: float, far_m: float):
        with self._lock:
            try:
                self._conn.send((body_pose, [float(q) for q in joint_positions],
                                 (position, orientation_xyzw, width, height, fov_y_deg, near_m, far_m)))
                return self._conn.recv()
            except (EOFError, OSError) as exc:
                raise RenderError(f"the render process is gone ({type(exc).__name__})") from None

    def close(self) -> None:
        with self._lock:
            try:
                self._conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
