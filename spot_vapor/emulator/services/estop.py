"""E-Stop: configuration, endpoint registration, challenge/response check-ins, stop levels.

Semantics that matter for safety:
- The robot's stop level is CUT unless at least one endpoint is registered and every registered endpoint last
  checked in at ESTOP_LEVEL_NONE within its timeout (EmulatedRobot.stop_level / _check_estop_timeouts).
- A check-in is valid only with response == ~challenge (64-bit); each valid check-in issues a new challenge.
- Deregistering or replacing the configuration while motors are on is refused (STATUS_MOTORS_ON), as on a robot.
- The system status reports each endpoint's time since its last valid check-in, as a robot does (a client refuses to
  power on next to an endpoint that went silent); the emulated operator E-Stop checks in all the time.
"""

from __future__ import annotations

import ctypes
import secrets

from bosdyn.api import estop_pb2, estop_service_pb2_grpc

from spot_vapor.emulator.robot import EstopEndpointState
from spot_vapor.emulator.services.common import rpc, set_duration

LEVEL_NONE = estop_pb2.ESTOP_LEVEL_NONE


def _to_proto(ep: EstopEndpointState, proto) -> None:
    proto.role, proto.name, proto.unique_id = ep.role, ep.name, ep.unique_id
    set_duration(proto.timeout, ep.timeout_s)
    set_duration(proto.cut_power_timeout, ep.cut_power_timeout_s)


def _from_proto(proto) -> EstopEndpointState:
    timeout = proto.timeout.seconds + proto.timeout.nanos * 1e-9
    cut = proto.cut_power_timeout.seconds + proto.cut_power_timeout.nanos * 1e-9
    return EstopEndpointState(unique_id=proto.unique_id or secrets.token_hex(4), name=proto.name, role=proto.role,
                              timeout_s=timeout if timeout > 0 else 10.0, cut_power_timeout_s=cut)


class EstopServicer(estop_service_pb2_grpc.EstopServiceServicer):
    def __init__(self, robot):
        self.robot = robot

    def _config(self, proto) -> None:
        proto.unique_id = self.robot.estop_config_id
        for ep in self.robot.estop_endpoints.values():
            _to_proto(ep, proto.endpoints.add())

    @rpc(estop_pb2.GetEstopConfigResponse)
    def GetEstopConfig(self, request, response, context):
        with self.robot.lock:
            self._config(response.active_config)

    @rpc(estop_pb2.SetEstopConfigResponse)
    def SetEstopConfig(self, request, response, context):
        robot = self.robot
        with robot.lock:
            if request.target_config_id != robot.estop_config_id:
                response.status = estop_pb2.SetEstopConfigResponse.STATUS_INVALID_ID
            elif robot.motors_on:
                response.status = estop_pb2.SetEstopConfigResponse.STATUS_MOTORS_ON
            else:
                robot.estop_endpoints = {}
                for proto in request.config.endpoints:
                    ep = _from_proto(proto)
                    ep.unique_id = secrets.token_hex(4)
                    robot.estop_endpoints[ep.unique_id] = ep
                robot.estop_config_id = secrets.token_hex(4)
                response.status = estop_pb2.SetEstopConfigResponse.STATUS_SUCCESS
            self._config(response.active_config)
        if response.status == estop_pb2.SetEstopConfigResponse.STATUS_SUCCESS:
            robot.event(f"estop config replaced ({len(request.config.endpoints)} endpoint(s))")

    @rpc(estop_pb2.RegisterEstopEndpointResponse)
    def RegisterEstopEndpoint(self, request, response, context):
        robot = self.robot
        response.request.CopyFrom(request)
        with robot.lock:
            if request.target_config_id != robot.estop_config_id:
                response.status = estop_pb2.RegisterEstopEndpointResponse.STATUS_CONFIG_MISMATCH
                return
            # The SDK names the target slot by role only (unique_id empty): take the first slot with that role.
            target = robot.estop_endpoints.get(request.target_endpoint.unique_id) or next(
                (e for e in robot.estop_endpoints.values()
                 if e.role == request.target_endpoint.role and not e.external), None)
            if target is None:
                response.status = estop_pb2.RegisterEstopEndpointResponse.STATUS_ENDPOINT_MISMATCH
                return
            ep = _from_proto(request.new_endpoint)
            ep.unique_id, ep.role = target.unique_id, target.role
            ep.registered, ep.level = True, estop_pb2.ESTOP_LEVEL_CUT
            ep.last_valid_checkin = robot.robot_time()
            robot.estop_endpoints[ep.unique_id] = ep
            _to_proto(ep, response.new_endpoint)
            response.status = estop_pb2.RegisterEstopEndpointResponse.STATUS_SUCCESS
        robot.event(f"estop endpoint {ep.name!r} registered (timeout {ep.timeout_s:.1f} s)")

    @rpc(estop_pb2.DeregisterEstopEndpointResponse)
    def DeregisterEstopEndpoint(self, request, response, context):
        robot = self.robot
        response.request.CopyFrom(request)
        with robot.lock:
            ep = robot.estop_endpoints.get(request.target_endpoint.unique_id)
            if request.target_config_id != robot.estop_config_id:
                response.status = estop_pb2.DeregisterEstopEndpointResponse.STATUS_CONFIG_MISMATCH
                return
            if ep is None or not ep.registered:
                response.status = estop_pb2.DeregisterEstopEndpointResponse.STATUS_ENDPOINT_MISMATCH
                return
            if robot.motors_on:
                response.status = estop_pb2.DeregisterEstopEndpointResponse.STATUS_MOTORS_ON
                return
            ep.registered = False
            response.status = estop_pb2.DeregisterEstopEndpointResponse.STATUS_SUCCESS
        robot.event(f"estop endpoint {ep.name!r} deregistered")

    @rpc(estop_pb2.EstopCheckInResponse)
    def EstopCheckIn(self, request, response, context):
        robot = self.robot
        response.request.CopyFrom(request)
        with robot.lock:
            ep = robot.estop_endpoints.get(request.endpoint.unique_id)
            if ep is None or not ep.registered:
                response.status = estop_pb2.EstopCheckInResponse.STATUS_ENDPOINT_UNKNOWN
                return
            expected = ctypes.c_ulonglong(~ep.challenge).value
            valid = ep.challenge != 0 and request.response == expected
            ep.challenge = secrets.randbits(63) | 1
            response.challenge = ep.challenge
            if not valid:
                response.status = estop_pb2.EstopCheckInResponse.STATUS_INCORRECT_CHALLENGE_RESPONSE
                return
            ep.level = request.stop_level
            ep.last_valid_checkin = robot.robot_time()
            response.status = estop_pb2.EstopCheckInResponse.STATUS_OK
            if ep.level != LEVEL_NONE and robot.motors_on:
                robot.cut_motors(f"E-Stop endpoint {ep.name!r} asserted level {ep.level}")

    @rpc(estop_pb2.GetEstopSystemStatusResponse)
    def GetEstopSystemStatus(self, request, response, context):
        robot = self.robot
        with robot.lock:
            now = robot.robot_time()
            for ep in robot.estop_endpoints.values():
                if not ep.registered:
                    continue
                item = response.status.endpoints.add()
                _to_proto(ep, item.endpoint)
                item.stop_level = ep.level
                since = 0.0 if ep.external else max(0.0, now - ep.last_valid_checkin)
                set_duration(item.time_since_valid_response, since)
            response.status.stop_level = robot.stop_level()
