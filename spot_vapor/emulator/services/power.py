"""Power: motors on (refused while E-Stopped) and off, robot off, and ResetSafetyStop.

REQUEST_OFF_ROBOT sits the robot and cuts motor power (the emulator keeps serving: its "robot" stays reachable).
Requests the emulated robot has no hardware for (power cycle, payload ports, Wi-Fi radio, soft reboot: see its
hardware configuration) are CODE_INVALID_REQUEST. ResetSafetyStop: the primary safety stop resets (STATUS_OK); the
robot has no redundant safety stop (STATUS_INCOMPATIBLE_HARDWARE_ERROR).
"""

from __future__ import annotations

from bosdyn.api import power_pb2, power_service_pb2_grpc

from spot_vapor.emulator.services.common import InvalidRequest, rpc
from spot_vapor.emulator.services.lease import check_lease

Request = power_pb2.PowerCommandRequest
Reset = power_pb2.ResetSafetyStopRequest
ResetStatus = power_pb2.ResetSafetyStopResponse


class PowerServicer(power_service_pb2_grpc.PowerServiceServicer):
    def __init__(self, robot):
        self.robot = robot

    @rpc(power_pb2.PowerCommandResponse)
    def PowerCommand(self, request, response, context):
        robot = self.robot
        if not self._leased(request, response, power_pb2.STATUS_UNKNOWN):
            return
        if request.request == Request.REQUEST_ON_MOTORS:
            problem = robot.power_on()
            response.status = power_pb2.STATUS_ESTOPPED if problem else power_pb2.STATUS_SUCCESS
        elif request.request == Request.REQUEST_OFF_MOTORS:
            robot.power_off(safe=False)
            response.status = power_pb2.STATUS_SUCCESS
        elif request.request == Request.REQUEST_OFF_ROBOT:
            robot.sit()
            robot.power_off(safe=True)
            robot.event("robot power off requested: motors off, the emulator keeps serving")
            response.status = power_pb2.STATUS_SUCCESS
        else:
            raise InvalidRequest(f"power request {Request.Request.Name(request.request)} is not available on the "
                                 "emulated robot (see its hardware configuration)")
        response.power_command_id = robot.new_id()

    def _leased(self, request, response, refused_status) -> bool:
        """The request's lease is the current one; else the response says so with ``refused_status``."""
        if check_lease(self.robot, request.lease, response.lease_use_result):
            return True
        response.status = refused_status
        return False

    @rpc(power_pb2.PowerCommandFeedbackResponse)
    def PowerCommandFeedback(self, request, response, context):
        response.status = power_pb2.STATUS_SUCCESS

    @rpc(power_pb2.ResetSafetyStopResponse)
    def ResetSafetyStop(self, request, response, context):
        if not self._leased(request, response, ResetStatus.STATUS_UNKNOWN):
            return
        if request.safety_stop_type == Reset.SAFETY_STOP_PRIMARY:
            self.robot.event("primary safety stop reset")
            response.status = ResetStatus.STATUS_OK
        elif request.safety_stop_type == Reset.SAFETY_STOP_REDUNDANT:
            response.status = ResetStatus.STATUS_INCOMPATIBLE_HARDWARE_ERROR
        else:
            response.status = ResetStatus.STATUS_UNKNOWN_STOP_TYPE
