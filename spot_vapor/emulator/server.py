"""The Spot API emulator: a TLS gRPC server on 127.0.0.1 serving the services the Spot backend uses, backed by a
simulator (anything with the SimBackend methods), plus the VLP-16 UDP stream.

    server = EmulatorServer(sim, EmulatorOptions(port=0, ca_out="/tmp/ca.pem"))
    server.start()          # -> server.port, server.ca_path, server.data_buffer_path
    ...
    server.stop()

The unmodified bosdyn-client connects with ``create_standard_sdk(name, cert_resource_glob=str(server.ca_path))``,
``sdk.create_robot("127.0.0.1")``, ``robot.update_secure_channel_port(server.port)``.
"""

from __future__ import annotations

import os
import tempfile
from concurrent import futures
from dataclasses import dataclass, field
from pathlib import Path

import grpc
from bosdyn.api import (auth_service_pb2_grpc, data_buffer_service_pb2_grpc, directory_service_pb2_grpc,
                        estop_service_pb2_grpc, image_service_pb2_grpc, lease_service_pb2_grpc,
                        point_cloud_service_pb2_grpc, power_service_pb2_grpc, robot_command_service_pb2_grpc,
                        robot_id_service_pb2_grpc, robot_state_service_pb2_grpc, time_sync_service_pb2_grpc)

from spot_vapor.emulator import tls
from spot_vapor.emulator.faults import Fault
from spot_vapor.emulator.robot import EmulatedRobot
from spot_vapor.config.sim import LocomotionConfig
from spot_vapor.emulator.services.common import Gate
from spot_vapor.emulator.services.data_buffer import DataBufferLog, DataBufferServicer
from spot_vapor.emulator.services.estop import EstopServicer
from spot_vapor.emulator.services.identity import (AUTHORITIES, AuthServicer, DirectoryServicer,
                                                       RobotIdServicer)
from spot_vapor.emulator.services.image import ImageServicer
from spot_vapor.emulator.services.lease import LeaseServicer
from spot_vapor.emulator.services.point_cloud import PointCloudServicer
from spot_vapor.emulator.services.power import PowerServicer
from spot_vapor.emulator.services.robot_command import RobotCommandServicer
from spot_vapor.emulator.services.robot_state import RobotStateServicer
from spot_vapor.emulator.services.time_sync import TimeSyncServicer
from spot_vapor.emulator.vlp16_sender import Vlp16Sender

HOST = "127.0.0.1"  # loopback only, by design


@dataclass
class EmulatorOptions:
    port: int = 0                       # 0: pick a free port
    velodyne_port: int | None = 2368    # None: no VLP-16 stream
    ca_out: str | None = None           # where the CA certificate goes; None: spot-vapor-emulator-<port>-ca.pem in
                                        # the temp directory
    clock_offset_s: float = 0.0
    faults: tuple[Fault, ...] = ()
    external_estop: bool = False        # emulate an operator's E-Stop endpoint that is already checking in
    username: str = "user"
    password: str = field(default="password", repr=False)
    data_buffer_out: str | None = None  # the data-buffer log; None: spot-vapor-emulator-<port>-data-buffer.jsonl
                                        # beside the CA file
    lidar_mount_z_m: float = 0.20
    max_command_duration_s: float = 5.0
    locomotion: LocomotionConfig | None = None   # the simulator's velocity limits (trajectory tracking)
    image_size: tuple[int, int] = (160, 120)     # rendered camera images, width x height
    renderer: object | None = None               # a RenderWorker (renders in its own process); None: in-process
    workers: int = 16


class EmulatorServer:
    def __init__(self, sim, options: EmulatorOptions, log=None):
        self.options = options
        self.robot = EmulatedRobot(sim, clock_offset_s=options.clock_offset_s, faults=options.faults,
                                   external_estop=options.external_estop,
                                   max_command_duration_s=options.max_command_duration_s,
                                   locomotion=options.locomotion, log=log)
        self.port: int | None = None
        self.ca_path: Path | None = None
        self.data_buffer_path: Path | None = None
        self._data_buffer: DataBufferLog | None = None
        self._server: grpc.Server | None = None
        self._sender: Vlp16Sender | None = None

    def start(self) -> "EmulatorServer":
        o, robot = self.options, self.robot
        material = tls.generate(AUTHORITIES)
        server = grpc.server(futures.ThreadPoolExecutor(max_workers=o.workers, thread_name_prefix="emulator-rpc"),
                             interceptors=[Gate(robot)])
        robot_id_service_pb2_grpc.add_RobotIdServiceServicer_to_server(RobotIdServicer(robot), server)
        auth_service_pb2_grpc.add_AuthServiceServicer_to_server(AuthServicer(robot, o.username, o.password), server)
        directory_service_pb2_grpc.add_DirectoryServiceServicer_to_server(DirectoryServicer(robot), server)
        time_sync_service_pb2_grpc.add_TimeSyncServiceServicer_to_server(TimeSyncServicer(robot), server)
        lease_service_pb2_grpc.add_LeaseServiceServicer_to_server(LeaseServicer(robot), server)
        estop_service_pb2_grpc.add_EstopServiceServicer_to_server(EstopServicer(robot), server)
        power_service_pb2_grpc.add_PowerServiceServicer_to_server(PowerServicer(robot), server)
        robot_state_service_pb2_grpc.add_RobotStateServiceServicer_to_server(RobotStateServicer(robot), server)
        robot_command_service_pb2_grpc.add_RobotCommandServiceServicer_to_server(RobotCommandServicer(robot), server)
        point_cloud_service_pb2_grpc.add_PointCloudServiceServicer_to_server(
            PointCloudServicer(robot, o.lidar_mount_z_m), server)
        image_service_pb2_grpc.add_ImageServiceServicer_to_server(
            ImageServicer(robot, *o.image_size, renderer=o.renderer), server)
        credentials = grpc.ssl_server_credentials([(material.server_key_pem, material.server_cert_pem)])
        self.port = server.add_secure_port(f"{HOST}:{o.port}", credentials)
        # Default CA file named after the port, so that emulators running side by side never share one.
        self.ca_path = tls.write_ca(o.ca_out or os.path.join(tempfile.gettempdir(),
                                                             f"spot-vapor-emulator-{self.port}-ca.pem"),
                                    material.ca_cert_pem)
        self.data_buffer_path = Path(o.data_buffer_out or self.ca_path.parent
                                     / f"spot-vapor-emulator-{self.port}-data-buffer.jsonl")
        self._data_buffer = DataBufferLog(self.data_buffer_path)
        data_buffer_service_pb2_grpc.add_DataBufferServiceServicer_to_server(
            DataBufferServicer(robot, self._data_buffer), server)
        robot.start()
        server.start()
        self._server = server
        if o.velodyne_port is not None:
            self._sender = Vlp16Sender(robot, o.velodyne_port, o.lidar_mount_z_m)
            self._sender.start()
        return self

    def stop(self) -> None:
        self.robot.closing = True
        if self.options.ca_out is None and self.ca_path is not None:
            try:
                self.ca_path.unlink()   # the default CA file is ours; one the user named stays
            except OSError:
                pass
        if self._sender:
            self._sender.close()
        if self._server:
            self._server.stop(grace=0.5).wait(timeout=5.0)
        if self._data_buffer:
            self._data_buffer.close()
        if self.options.renderer is not None:
            self.options.renderer.close()
        self.robot.close()

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()
