"""What every emulated service shares: response headers, timestamps, the token registry and the RPC gate.

The SDK client checks ``header.error.code == CODE_OK`` on every response and time sync reads the request-received and
response timestamps, so ``rpc`` fills the whole header on every response. ``Gate`` is a server interceptor that
answers nothing while the "drop" fault is active and rejects calls without a valid user token (all but GetAuthToken
and GetRobotId, which a robot also serves before login).
"""

from __future__ import annotations

import functools
import math
import time

import grpc
from bosdyn.api import header_pb2

PUBLIC_METHODS = ("/bosdyn.api.AuthService/GetAuthToken", "/bosdyn.api.RobotIdService/GetRobotId")


def set_timestamp(ts, seconds: float) -> None:
    whole = math.floor(seconds)
    ts.seconds = int(whole)
    ts.nanos = int(round((seconds - whole) * 1e9)) % 1_000_000_000


def set_duration(d, seconds: float) -> None:
    d.seconds = int(seconds) if seconds >= 0 else -int(-seconds)
    d.nanos = int(round((seconds - d.seconds) * 1e9))


def timestamp_s(ts) -> float:
    return ts.seconds + ts.nanos * 1e-9


def duration_s(d) -> float:
    return d.seconds + d.nanos * 1e-9


class InvalidRequest(Exception):
    """Raised by a handler: the response header says CODE_INVALID_REQUEST with this message."""


def rpc(response_type):
    """Decorate a servicer method ``fn(self, request, response, context)``: builds the response, fills its header."""

    def decorator(fn):
        @functools.wraps(fn)
        def wrapper(self, request, context):
            received = self.robot.robot_time()
            response = response_type()
            try:
                fn(self, request, response, context)
                code, message = header_pb2.CommonError.CODE_OK, ""
            except InvalidRequest as exc:
                response = response_type()
                code, message = header_pb2.CommonError.CODE_INVALID_REQUEST, str(exc)
            except Exception as exc:  # a bug or a simulator refusal: answer like a robot would, and say it
                response = response_type()
                code, message = header_pb2.CommonError.CODE_INTERNAL_SERVER_ERROR, f"{type(exc).__name__}: {exc}"
                self.robot.event(f"internal error in {fn.__name__}: {message}")
            header = response.header
            header.request_header.CopyFrom(request.header)
            set_timestamp(header.request_received_timestamp, received)
            set_timestamp(header.response_timestamp, self.robot.robot_time())
            header.error.code = code
            header.error.message = message
            return response

        return wrapper

    return decorator


class Gate(grpc.ServerInterceptor):
    """Token check and the "drop" fault, in front of every RPC."""

    def __init__(self, robot):
        self.robot = robot

    def intercept_service(self, continuation, handler_call_details):
        handler = continuation(handler_call_details)
        if handler is None or handler.unary_unary is None:
            return handler
        method = handler_call_details.method
        metadata = dict(handler_call_details.invocation_metadata or ())
        inner = handler.unary_unary
        robot = self.robot

        def gated(request, context):
            if robot.dropped:
                # A dead link: nothing comes back. Hold the call until the client gives up (its deadline) or the
                # server stops, so no handler thread is stuck forever.
                while context.is_active() and not robot.closing:
                    time.sleep(0.05)
                context.abort(grpc.StatusCode.UNAVAILABLE, "link dropped")
            if method not in PUBLIC_METHODS:
                token = metadata.get("authorization", "")
                if not token.startswith("Bearer ") or token[len("Bearer "):] not in robot.tokens:
                    context.abort(grpc.StatusCode.UNAUTHENTICATED, "missing or invalid user token")
            return inner(request, context)

        return grpc.unary_unary_rpc_method_handler(gated, request_deserializer=handler.request_deserializer,
                                                   response_serializer=handler.response_serializer)
