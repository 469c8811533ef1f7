"""DataBuffer ("data-buffer"): operator comments, text messages and events, appended to the emulator's log file.

The log (JSON lines, append-safe: one flushed line per record) starts with {"format": FORMAT}; then one object per
record: kind ("operator_comment" | "text_message" | "event"), received (robot time), timestamp (the record's own,
robot time; its receive time when unset, as a robot does), client (the request header's client name), message and,
for text messages and events, their source / level / tag or type. Data blobs and signal ticks are not served
(UNIMPLEMENTED, the gRPC default).
"""

from __future__ import annotations

import json
import os
import threading
from pathlib import Path

from bosdyn.api import data_buffer_pb2, data_buffer_service_pb2_grpc

from spot_vapor.emulator.services.common import rpc, timestamp_s

FORMAT = "spot-vapor-emulator-data-buffer/1"


class DataBufferLog:
    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._lock = threading.Lock()
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file = open(self.path, "a", encoding="utf-8")
        if new:
            self._write({"format": FORMAT})

    def _write(self, record: dict) -> None:
        with self._lock:
            self._file.write(json.dumps(record) + "\n")
            self._file.flush()
            os.fsync(self._file.fileno())

    def append(self, kind: str, received: float, client: str, message: str, timestamp=None, **extra) -> None:
        stamp = timestamp_s(timestamp) if timestamp is not None and timestamp.ByteSize() else received
        self._write({"kind": kind, "received": received, "timestamp": stamp, "client": client, "message": message,
                     **extra})

    def close(self) -> None:
        with self._lock:
            self._file.close()


class DataBufferServicer(data_buffer_service_pb2_grpc.DataBufferServiceServicer):
    def __init__(self, robot, log: DataBufferLog):
        self.robot, self.log = robot, log

    @rpc(data_buffer_pb2.RecordOperatorCommentsResponse)
    def RecordOperatorComments(self, request, response, context):
        now = self.robot.robot_time()
        for comment in request.operator_comments:
            self.log.append("operator_comment", now, request.header.client_name, comment.message, comment.timestamp)
            self.robot.event(f"operator comment: {comment.message!r}")

    @rpc(data_buffer_pb2.RecordTextMessagesResponse)
    def RecordTextMessages(self, request, response, context):
        now = self.robot.robot_time()
        for text in request.text_messages:
            self.log.append("text_message", now, request.header.client_name, text.message, text.timestamp,
                            source=text.source, level=data_buffer_pb2.TextMessage.Level.Name(text.level),
                            tag=text.tag)

    @rpc(data_buffer_pb2.RecordEventsResponse)
    def RecordEvents(self, request, response, context):
        now = self.robot.robot_time()
        for event in request.events:
            self.log.append("event", now, request.header.client_name, event.description, event.start_time,
                            type=event.type, source=event.source)
