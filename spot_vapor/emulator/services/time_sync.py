"""TimeSync: NTP-style estimate of each client's clock against the robot clock (which carries --clock-offset).

A request without a clock identifier (a new client), or with one this run did not hand out, gets a new identifier
("<run id>-<n>", the run id new every emulator run) and a fresh estimate of its own: STATUS_MORE_SAMPLES_NEEDED
until its first complete round trip. The client sends the previous round trip's four timestamps (client tx/rx in
its clock, server rx/tx in robot time).
    skew = ((server_rx - client_tx) + (server_tx - client_rx)) / 2      (robot minus client)
    rtt  = (client_rx - client_tx) - (server_tx - server_rx)
A client's best estimate is the lowest-rtt sample of its last 16; STATUS_OK once there is one.
"""

from __future__ import annotations

import collections
import itertools

from bosdyn.api import time_sync_pb2, time_sync_service_pb2_grpc

from spot_vapor.emulator.services.common import rpc, set_duration, set_timestamp, timestamp_s

SAMPLES = 16


class TimeSyncServicer(time_sync_service_pb2_grpc.TimeSyncServiceServicer):
    def __init__(self, robot):
        self.robot = robot
        self._clients: dict[str, collections.deque] = {}
        self._numbers = itertools.count(1)

    @rpc(time_sync_pb2.TimeSyncUpdateResponse)
    def TimeSyncUpdate(self, request, response, context):
        robot = self.robot
        with robot.lock:
            clock_id = request.clock_identifier
            samples = self._clients.get(clock_id)
            if samples is None:         # a new client (or one from another run): its own, fresh estimate
                clock_id = f"{robot.run_id}-{next(self._numbers)}"
                samples = self._clients[clock_id] = collections.deque(maxlen=SAMPLES)
                robot.event(f"time sync: new client {request.header.client_name!r}, clock {clock_id}")
            else:
                rt = request.previous_round_trip
                if rt.HasField("client_tx") and rt.HasField("client_rx"):
                    ctx, srx, stx, crx = (timestamp_s(rt.client_tx), timestamp_s(rt.server_rx),
                                          timestamp_s(rt.server_tx), timestamp_s(rt.client_rx))
                    skew = ((srx - ctx) + (stx - crx)) / 2.0
                    rtt = (crx - ctx) - (stx - srx)
                    samples.append((rtt, skew, robot.robot_time()))
                    set_duration(response.previous_estimate.round_trip_time, rtt)
                    set_duration(response.previous_estimate.clock_skew, skew)
            best = min(samples) if samples else None
        response.clock_identifier = clock_id
        if best is not None:
            rtt, skew, when = best
            response.state.status = time_sync_pb2.TimeSyncState.STATUS_OK
            set_duration(response.state.best_estimate.round_trip_time, rtt)
            set_duration(response.state.best_estimate.clock_skew, skew)
            set_timestamp(response.state.measurement_time, when)
        else:
            response.state.status = time_sync_pb2.TimeSyncState.STATUS_MORE_SAMPLES_NEEDED
