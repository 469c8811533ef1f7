"""Lease: one resource, "body"; epochs, sequence numbers, takeover, retain, return.

A request's lease is compared by its root sequence number (the SDK's wallet appends sub-lease numbers): equal is
current, lower is OLDER (someone took the lease since), another epoch is WRONG_EPOCH.
"""

from __future__ import annotations

from bosdyn.api import lease_pb2, lease_service_pb2_grpc

from spot_vapor.emulator.robot import BODY_RESOURCE
from spot_vapor.emulator.services.common import rpc

_USE_STATUS = {
    "ok": lease_pb2.LeaseUseResult.STATUS_OK,
    "older": lease_pb2.LeaseUseResult.STATUS_OLDER,
    "wrong_epoch": lease_pb2.LeaseUseResult.STATUS_WRONG_EPOCH,
    "unmanaged": lease_pb2.LeaseUseResult.STATUS_UNMANAGED,
}


def current_lease(robot, lease) -> None:
    lease.resource = BODY_RESOURCE
    lease.epoch = robot.lease.epoch
    lease.sequence[:] = [robot.lease.sequence]
    lease.client_names[:] = [robot.lease.owner] if robot.lease.owner else []


def check_lease(robot, request_lease, result) -> bool:
    """Fill ``result`` (a LeaseUseResult) for ``request_lease``; True when the lease is the current one."""
    seq0 = request_lease.sequence[0] if len(request_lease.sequence) else -1
    verdict = robot.lease_check(request_lease.epoch, seq0) if request_lease.resource == BODY_RESOURCE else "unmanaged"
    result.status = _USE_STATUS[verdict]
    result.attempted_lease.CopyFrom(request_lease)
    with robot.lock:
        current_lease(robot, result.latest_known_lease)
        result.owner.client_name = robot.lease.owner
    return verdict == "ok"


class LeaseServicer(lease_service_pb2_grpc.LeaseServiceServicer):
    def __init__(self, robot):
        self.robot = robot

    def _grant(self, request, response, take: bool):
        robot = self.robot
        if request.resource != BODY_RESOURCE:
            response.status = response.STATUS_INVALID_RESOURCE
            return
        client = request.header.client_name or "unnamed client"
        with robot.lock:
            stale = robot.robot_time() - robot.lease.last_retain > robot.lease_stale_s
            if not take and robot.lease.owner and robot.lease.owner != client and not stale:
                response.status = lease_pb2.AcquireLeaseResponse.STATUS_RESOURCE_ALREADY_CLAIMED
                response.lease_owner.client_name = robot.lease.owner
                return
            if robot.lease.owner and robot.lease.owner != client:
                robot.stop()
            robot.lease.sequence += 1
            robot.lease.owner = client
            robot.lease.last_retain = robot.robot_time()
            current_lease(robot, response.lease)
            response.lease_owner.client_name = client
            response.status = response.STATUS_OK
        robot.event(f"lease {'taken' if take else 'acquired'} by {client!r} (sequence {robot.lease.sequence})")

    @rpc(lease_pb2.AcquireLeaseResponse)
    def AcquireLease(self, request, response, context):
        self._grant(request, response, take=False)

    @rpc(lease_pb2.TakeLeaseResponse)
    def TakeLease(self, request, response, context):
        self._grant(request, response, take=True)

    @rpc(lease_pb2.ReturnLeaseResponse)
    def ReturnLease(self, request, response, context):
        result = lease_pb2.LeaseUseResult()
        if check_lease(self.robot, request.lease, result):
            with self.robot.lock:
                self.robot.lease.owner = ""
            response.status = lease_pb2.ReturnLeaseResponse.STATUS_OK
            self.robot.event("lease returned")
        else:
            response.status = lease_pb2.ReturnLeaseResponse.STATUS_NOT_ACTIVE_LEASE

    @rpc(lease_pb2.RetainLeaseResponse)
    def RetainLease(self, request, response, context):
        check_lease(self.robot, request.lease, response.lease_use_result)

    @rpc(lease_pb2.ListLeasesResponse)
    def ListLeases(self, request, response, context):
        resource = response.resources.add()
        resource.resource = BODY_RESOURCE
        with self.robot.lock:
            current_lease(self.robot, resource.lease)
            resource.lease_owner.client_name = self.robot.lease.owner
