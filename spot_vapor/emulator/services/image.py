"""Image ("image"): Spot's five body cameras rendered from the simulator, visual and depth.

Sources: ``<camera>_fisheye_image`` (visual; frame ``<camera>_fisheye``) and ``<camera>_depth`` (depth; frame
``<camera>``) for camera in frontleft, frontright, left, right, back. Each camera is a pinhole (intrinsics in
ListImageSources and in every response's source) at a mount pose on the body like a Spot's (the front pair crossed,
looking ahead and down; the side and back cameras looking out and down); its optical frame has z along the optical
axis, x right, y down. The shot's transforms snapshot holds the robot's frames and body_tform_<camera frame>.

Rendering (PyBullet's TinyRenderer) happens on request only, at ``width`` x ``height``, one render serving a
camera's visual and depth image while the simulator's time has not moved on. With a ``renderer``
(emulator/renderer.RenderWorker, what ``spot-vapor emulate`` uses) it runs in a process of its own from the
robot's pose and joint angles, so the physics and the other RPCs go on meanwhile; without one the simulator's own
``render_camera`` renders under the robot's lock, pausing the physics thread for the render.

Formats: visual PIXEL_FORMAT_GREYSCALE_U8 (a Spot's fisheye cameras are greyscale; the default) or RGB_U8, as
FORMAT_JPEG (the default; quality_percent, default 75) or FORMAT_RAW; depth PIXEL_FORMAT_DEPTH_U16 in millimetres
(depth_scale 1000, 0 where nothing is within range) as FORMAT_RAW. resize_ratio in (0, 1] scales the image.
Anything else is the matching STATUS_UNSUPPORTED_*; an unknown source STATUS_UNKNOWN_CAMERA; a simulator that
cannot render (the stand-in, or a render process that has gone) STATUS_IMAGE_DATA_ERROR.
"""

from __future__ import annotations

import io
import math
import threading
from dataclasses import dataclass

import numpy as np
from bosdyn.api import image_pb2, image_service_pb2_grpc
from bosdyn.client.math_helpers import Quat, SE3Pose

from spot_vapor.emulator.renderer import RenderError
from spot_vapor.emulator.services.common import rpc, set_timestamp
from spot_vapor.emulator.services.robot_state import fill_snapshot

Image = image_pb2.Image
Source = image_pb2.ImageSource
Status = image_pb2.ImageResponse
DEPTH_SCALE = 1000.0          # depth pixels per metre (millimetres)
NEAR_M, FAR_M = 0.1, 20.0     # rendering clip planes; depth beyond FAR_M reads 0
FOV_Y_DEG = 75.0
DEFAULT_JPEG_QUALITY = 75


def _mount(x: float, y: float, z: float, yaw: float, pitch_down: float) -> SE3Pose:
    """body_tform_camera for a camera at (x, y, z) looking along ``yaw``, tilted ``pitch_down`` below level."""
    base = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])   # optical x, y, z in body axes
    cz, sz, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch_down), math.sin(pitch_down)
    rz = np.array([[cz, -sz, 0.0], [sz, cz, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    return SE3Pose(x, y, z, Quat.from_matrix(rz @ ry @ base))


# camera -> body_tform_camera: the front pair at the nose, crossed (the left camera looks right); sides and back.
CAMERAS = {
    "frontleft": _mount(0.415, 0.037, -0.02, -0.35, 0.35),
    "frontright": _mount(0.415, -0.037, -0.02, 0.35, 0.35),
    "left": _mount(-0.12, 0.11, 0.0, math.pi / 2, 0.25),
    "right": _mount(-0.12, -0.11, 0.0, -math.pi / 2, 0.25),
    "back": _mount(-0.42, 0.0, 0.0, math.pi, 0.25),
}


@dataclass(frozen=True)
class SourceInfo:
    name: str
    camera: str
    frame: str
    depth: bool


SOURCES = {s.name: s for cam in CAMERAS for s in (SourceInfo(f"{cam}_fisheye_image", cam, f"{cam}_fisheye", False),
                                                   SourceInfo(f"{cam}_depth", cam, cam, True))}


class ImageServicer(image_service_pb2_grpc.ImageServiceServicer):
    def __init__(self, robot, width: int = 160, height: int = 120, renderer=None):
        self.robot, self.width, self.height, self.renderer = robot, int(width), int(height), renderer
        self.focal = (self.height / 2) / math.tan(math.radians(FOV_Y_DEG) / 2)
        self._cache: dict[str, tuple[float, float, object, np.ndarray, np.ndarray]] = {}
        self._cache_lock = threading.Lock()

    def _source(self, proto, info: SourceInfo) -> None:
        proto.name = info.name
        proto.cols, proto.rows = self.width, self.height
        intr = proto.pinhole.intrinsics
        intr.focal_length.x = intr.focal_length.y = self.focal
        intr.principal_point.x, intr.principal_point.y = self.width / 2, self.height / 2
        if info.depth:
            proto.image_type = Source.IMAGE_TYPE_DEPTH
            proto.depth_scale = DEPTH_SCALE
            proto.pixel_formats[:] = [Image.PIXEL_FORMAT_DEPTH_U16]
            proto.image_formats[:] = [Image.FORMAT_RAW]
        else:
            proto.image_type = Source.IMAGE_TYPE_VISUAL
            proto.pixel_formats[:] = [Image.PIXEL_FORMAT_GREYSCALE_U8, Image.PIXEL_FORMAT_RGB_U8]
            proto.image_formats[:] = [Image.FORMAT_JPEG, Image.FORMAT_RAW]

    def _render(self, camera: str):
        """(robot time, body pose, rgb, depth) of a camera now; cached while the simulator's time stands still."""
        robot = self.robot
        with robot.lock:
            sim_time = robot.sim.now()
            with self._cache_lock:
                hit = self._cache.get(camera)
            if hit is not None and hit[0] == sim_time:
                return hit[1:]
            when = robot.robot_time()
            (x, y, z), (qx, qy, qz, qw) = body_pose = robot.sim.body_pose()
            joints = robot.sim.read_state().joint_position if self.renderer is not None else None
            world_t_cam = SE3Pose(x, y, z, Quat(w=qw, x=qx, y=qy, z=qz)) * CAMERAS[camera]
            rot = world_t_cam.rot
            view = ((world_t_cam.x, world_t_cam.y, world_t_cam.z), (rot.x, rot.y, rot.z, rot.w), self.width,
                    self.height, FOV_Y_DEG, NEAR_M, FAR_M)
            if self.renderer is None:
                rgb, depth = robot.sim.render_camera(*view)
        if self.renderer is not None:
            rgb, depth = self.renderer.render(body_pose, joints, *view)     # RenderError when the process is gone
        entry = (sim_time, when, body_pose, rgb, depth)
        with self._cache_lock:
            self._cache[camera] = entry
        return entry[1:]

    @rpc(image_pb2.ListImageSourcesResponse)
    def ListImageSources(self, request, response, context):
        for info in SOURCES.values():
            self._source(response.image_sources.add(), info)

    @rpc(image_pb2.GetImageResponse)
    def GetImage(self, request, response, context):
        for req in request.image_requests:
            self._image(req, response.image_responses.add())

    def _image(self, req, out) -> None:
        info = SOURCES.get(req.image_source_name)
        if info is None:
            out.source.name = req.image_source_name
            out.status = Status.STATUS_UNKNOWN_CAMERA
            return
        self._source(out.source, info)
        if info.depth:
            pixel = req.pixel_format or Image.PIXEL_FORMAT_DEPTH_U16
            fmt = req.image_format or Image.FORMAT_RAW
        else:
            pixel = req.pixel_format or Image.PIXEL_FORMAT_GREYSCALE_U8
            fmt = req.image_format or Image.FORMAT_JPEG
        if pixel not in out.source.pixel_formats:
            out.status = Status.STATUS_UNSUPPORTED_PIXEL_FORMAT_REQUESTED
            return
        if fmt not in out.source.image_formats:
            out.status = Status.STATUS_UNSUPPORTED_IMAGE_FORMAT_REQUESTED
            return
        ratio = req.resize_ratio or 1.0
        if not 0.0 < ratio <= 1.0:
            out.status = Status.STATUS_UNSUPPORTED_RESIZE_RATIO_REQUESTED
            return
        if self.renderer is None and not hasattr(self.robot.sim, "render_camera"):
            out.status = Status.STATUS_IMAGE_DATA_ERROR
            return
        try:
            when, body_pose, rgb, depth = self._render(info.camera)
        except RenderError as exc:
            self.robot.event(f"image {info.name}: {exc}")
            out.status = Status.STATUS_IMAGE_DATA_ERROR
            return
        if info.depth:
            pixels = np.where(np.isfinite(depth), np.round(depth * DEPTH_SCALE), 0).astype(np.uint16)
        elif pixel == Image.PIXEL_FORMAT_GREYSCALE_U8:
            pixels = (rgb @ np.array([0.299, 0.587, 0.114])).round().astype(np.uint8)
        else:
            pixels = rgb
        if ratio < 1.0:
            rows = max(1, int(round(pixels.shape[0] * ratio)))
            cols = max(1, int(round(pixels.shape[1] * ratio)))
            pixels = pixels[(np.arange(rows) / ratio).astype(int)][:, (np.arange(cols) / ratio).astype(int)]
        shot = out.shot
        set_timestamp(shot.acquisition_time, when)
        shot.frame_name_image_sensor = info.frame
        fill_snapshot(shot.transforms_snapshot, body_pose, [(info.frame, CAMERAS[info.camera])])
        image = shot.image
        image.rows, image.cols = pixels.shape[:2]
        image.pixel_format = pixel
        image.format = fmt
        if fmt == Image.FORMAT_JPEG:
            from PIL import Image as PilImage

            buffer = io.BytesIO()
            PilImage.fromarray(pixels).save(buffer, format="JPEG", quality=int(req.quality_percent
                                                                                 or DEFAULT_JPEG_QUALITY))
            image.data = buffer.getvalue()
        else:
            image.data = np.ascontiguousarray(pixels).tobytes()
        out.status = Status.STATUS_OK
