"""Spot SDK exceptions -> one clear sentence for the user (what happened, what to do). No tracebacks, no secrets.

``describe(exc, doing)`` returns the message; ``is_link_error(exc)`` tells whether the robot is unreachable (then
further RPCs would only time out, so the backend skips straight to local clean-up).
"""

from __future__ import annotations

import grpc
from bosdyn.client import exceptions as sdk_exc
from bosdyn.client import lease as sdk_lease
from bosdyn.client import power as sdk_power
from bosdyn.client import robot_command as sdk_command
from bosdyn.client.auth import InvalidLoginError, InvalidTokenError

LINK_ERRORS = (sdk_exc.TimedOutError, sdk_exc.UnableToConnectToRobotError, sdk_exc.RetryableUnavailableError,
               sdk_exc.ProxyConnectionError)


def is_link_error(exc: BaseException) -> bool:
    return isinstance(exc, LINK_ERRORS) or _grpc_could_not_connect(exc)


def _grpc_could_not_connect(exc: BaseException) -> bool:
    """A gRPC UNAVAILABLE "failed to connect" error, whatever SDK class it was given.

    The SDK classifies an UNAVAILABLE error by searching its details for "429" and "502", and the details contain
    the robot's address: a TLS failure on port 34291 comes back as TooManyRequestsError, one on port 35021 as
    ServiceUnavailableError. gRPC's own status and wording are what say the robot was never reached.
    """
    error = getattr(exc, "error", None) if isinstance(exc, sdk_exc.RpcError) else None
    try:
        code, details = error.code(), error.details() or ""
    except Exception:      # not a grpc.Call (the SDK also wraps plain exceptions)
        return False
    return code is grpc.StatusCode.UNAVAILABLE and details.startswith("failed to connect")


def describe(exc: BaseException, doing: str) -> str:
    if is_link_error(exc) and doing == "connecting":
        return (f"cannot reach the robot ({type(exc).__name__}): check --hostname, --port and --ca (a CA that did "
                "not sign the robot's certificate fails the TLS handshake) and the network")
    if is_link_error(exc):
        return (f"lost connection to the robot while {doing} ({type(exc).__name__}): no answer in time. The robot "
                "stops by itself when its last velocity command ends; check the network link")
    if isinstance(exc, InvalidLoginError):
        return ("the robot rejected the login: check BOSDYN_CLIENT_USERNAME / BOSDYN_CLIENT_PASSWORD "
                "(credentials are read from the environment or a prompt only)")
    if isinstance(exc, (InvalidTokenError, sdk_exc.UnauthenticatedError)):
        return f"the robot rejected our session token while {doing}: log in again"
    if isinstance(exc, sdk_lease.ResourceAlreadyClaimedError):
        return ("the body lease is held by another client (e.g. the tablet): release control there, then retry "
                "(spot-vapor never takes the lease by force)")
    if isinstance(exc, (sdk_exc.LeaseUseError, sdk_lease.NoSuchLease, sdk_lease.LeaseNotOwnedByWallet)):
        return (f"the body lease was taken by another client while {doing}: that client now controls the robot; "
                "spot-vapor stopped")
    if isinstance(exc, sdk_power.EstoppedError):
        return "the robot is E-Stopped: release the E-Stop before powering on"
    if isinstance(exc, sdk_command.NotPoweredOnError):
        return f"the robot's motors are off while {doing} (E-Stop pressed or power cut); spot-vapor stopped"
    if isinstance(exc, sdk_command.ExpiredError):
        return (f"the robot rejected a command as already expired while {doing}: the robot clock and ours disagree "
                "(time sync lost?)")
    if isinstance(exc, sdk_command.TooDistantError):
        return (f"the robot rejected a command whose end time is too far ahead while {doing}: time sync is wrong")
    if isinstance(exc, sdk_command.NoTimeSyncError):
        return f"the robot has no time sync with us while {doing}"
    if isinstance(exc, sdk_command.BehaviorFaultError):
        return f"the robot reports a behavior fault while {doing}: clear it on the tablet"
    if isinstance(exc, sdk_exc.ResponseError):
        return f"the robot refused while {doing}: {type(exc).__name__}: {getattr(exc, 'error_message', '') or exc}"
    if isinstance(exc, sdk_exc.RpcError):
        return f"communication with the robot failed while {doing}: {type(exc).__name__}"
    return f"unexpected error while {doing}: {type(exc).__name__}: {exc}"
