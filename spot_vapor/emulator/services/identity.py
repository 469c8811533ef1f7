"""RobotId, Auth and Directory: who the robot is, login, and which services live at which authority."""

from __future__ import annotations

import hmac
import secrets

from bosdyn.api import (auth_pb2, auth_service_pb2_grpc, directory_pb2, directory_service_pb2_grpc, robot_id_pb2,
                        robot_id_service_pb2_grpc)

from spot_vapor.emulator.services.common import rpc

# (service name, service type, authority): what a Spot's directory lists for the services the backend uses.
SERVICES = (
    ("robot-id", "bosdyn.api.RobotIdService", "id.spot.robot"),
    ("auth", "bosdyn.api.AuthService", "auth.spot.robot"),
    ("directory", "bosdyn.api.DirectoryService", "api.spot.robot"),
    ("time-sync", "bosdyn.api.TimeSyncService", "api.spot.robot"),
    ("lease", "bosdyn.api.LeaseService", "api.spot.robot"),
    ("estop", "bosdyn.api.EstopService", "estop.spot.robot"),
    ("power", "bosdyn.api.PowerService", "power.spot.robot"),
    ("robot-state", "bosdyn.api.RobotStateService", "state.spot.robot"),
    ("robot-command", "bosdyn.api.RobotCommandService", "command.spot.robot"),
    ("velodyne-point-cloud", "bosdyn.api.PointCloudService", "velodyne-point-cloud.spot.robot"),
    ("image", "bosdyn.api.ImageService", "api.spot.robot"),
    ("data-buffer", "bosdyn.api.DataBufferService", "api.spot.robot"),
)
AUTHORITIES = sorted({authority for _, _, authority in SERVICES})


class RobotIdServicer(robot_id_service_pb2_grpc.RobotIdServiceServicer):
    def __init__(self, robot, serial: str = "spot-vapor-emulator-0001", nickname: str = "emulated-spot"):
        self.robot, self.serial, self.nickname = robot, serial, nickname

    @rpc(robot_id_pb2.RobotIdResponse)
    def GetRobotId(self, request, response, context):
        response.robot_id.serial_number = self.serial
        response.robot_id.species = "spot"
        response.robot_id.version = "V3"
        response.robot_id.nickname = self.nickname
        response.robot_id.software_release.version.major_version = 5
        response.robot_id.software_release.version.minor_version = 2


class AuthServicer(auth_service_pb2_grpc.AuthServiceServicer):
    """Accepts exactly one username/password pair; never logs either."""

    def __init__(self, robot, username: str, password: str):
        self.robot, self._username, self._password = robot, username, password

    @rpc(auth_pb2.GetAuthTokenResponse)
    def GetAuthToken(self, request, response, context):
        if request.token:
            if request.token in self.robot.tokens:
                response.status = auth_pb2.GetAuthTokenResponse.STATUS_OK
                response.token = request.token
            else:
                response.status = auth_pb2.GetAuthTokenResponse.STATUS_INVALID_TOKEN
            return
        ok = (hmac.compare_digest(request.username.encode(), self._username.encode())
              and hmac.compare_digest(request.password.encode(), self._password.encode()))
        if not ok:
            self.robot.event("login rejected")
            response.status = auth_pb2.GetAuthTokenResponse.STATUS_INVALID_LOGIN
            return
        token = secrets.token_urlsafe(24)
        self.robot.tokens.add(token)
        self.robot.event("login accepted")
        response.status = auth_pb2.GetAuthTokenResponse.STATUS_OK
        response.token = token


class DirectoryServicer(directory_service_pb2_grpc.DirectoryServiceServicer):
    def __init__(self, robot):
        self.robot = robot

    @staticmethod
    def _entry(entry, name, type_, authority):
        entry.name, entry.type, entry.authority = name, type_, authority

    @rpc(directory_pb2.ListServiceEntriesResponse)
    def ListServiceEntries(self, request, response, context):
        for name, type_, authority in SERVICES:
            self._entry(response.service_entries.add(), name, type_, authority)

    @rpc(directory_pb2.GetServiceEntryResponse)
    def GetServiceEntry(self, request, response, context):
        for name, type_, authority in SERVICES:
            if name == request.service_name:
                self._entry(response.service_entry, name, type_, authority)
                response.status = directory_pb2.GetServiceEntryResponse.STATUS_OK
                return
        response.status = directory_pb2.GetServiceEntryResponse.STATUS_NONEXISTENT_SERVICE
