"""PointCloud ("velodyne-point-cloud"): the latest simulated sweep as XYZ_32F in the sensor frame, no intensity.

As on a Spot with the EAP payload: the cloud's frame is the sensor's; its transforms snapshot gives body_tform_sensor
(a level mount ``mount_z_m`` above the body centre, the simulator's LiDAR mount). With the "stale-scan" fault the
service keeps returning the last cloud with its old acquisition time.
"""

from __future__ import annotations

import numpy as np
from bosdyn.api import point_cloud_pb2, point_cloud_service_pb2_grpc
from bosdyn.client.math_helpers import Quat, SE3Pose

from spot_vapor.emulator.services.common import rpc, set_timestamp
from spot_vapor.emulator.services.robot_state import SENSOR_FRAME, fill_snapshot

SOURCE_NAME = "velodyne-point-cloud"


class PointCloudServicer(point_cloud_service_pb2_grpc.PointCloudServiceServicer):
    def __init__(self, robot, mount_z_m: float):
        self.robot, self.mount_z_m = robot, mount_z_m

    def _source(self, source) -> None:
        source.name = SOURCE_NAME
        source.frame_name_sensor = SENSOR_FRAME

    @rpc(point_cloud_pb2.ListPointCloudSourcesResponse)
    def ListPointCloudSources(self, request, response, context):
        self._source(response.point_cloud_sources.add())

    @rpc(point_cloud_pb2.GetPointCloudResponse)
    def GetPointCloud(self, request, response, context):
        robot = self.robot
        for req in request.point_cloud_requests:
            out = response.point_cloud_responses.add()
            if req.point_cloud_source_name != SOURCE_NAME:
                out.status = point_cloud_pb2.PointCloudResponse.STATUS_UNKNOWN_SOURCE
                continue
            with robot.lock:
                scan, scan_time = robot.last_scan, robot.last_scan_robot_time
                body_pose = robot.sim.body_pose()
            cloud = out.point_cloud
            self._source(cloud.source)
            set_timestamp(cloud.source.acquisition_time, scan_time)
            fill_snapshot(cloud.source.transforms_snapshot, body_pose,
                          [(SENSOR_FRAME, SE3Pose(0.0, 0.0, self.mount_z_m, Quat()))])
            xyz = np.zeros((0, 3), np.float32) if scan is None else scan.points[:, :3].astype(np.float32).copy()
            xyz[:, 2] -= self.mount_z_m
            cloud.num_points = len(xyz)
            cloud.encoding = point_cloud_pb2.PointCloud.ENCODING_XYZ_32F
            cloud.data = xyz.tobytes()
            out.status = point_cloud_pb2.PointCloudResponse.STATUS_OK
