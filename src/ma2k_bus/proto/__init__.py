"""The wire layer: versioned message types, pure encode/decode, key expressions, and the
per-session keys and tags that authenticate a session's messages (:mod:`~ma2k_bus.proto.auth`).

Nothing here imports zenoh: the process modules carry these bytes over the bus.
"""

from ma2k_bus.proto.messages import (MAX_PAYLOAD, VERSION, VERSIONS, Announce, Box, Error, HalfPath, Message,
                                     NodeBatch, PlanRequest, PlanResult, ProtocolError, RobotCommand,
                                     RobotStatus, Termination, decode, encode)

__all__ = ["MAX_PAYLOAD", "VERSION", "VERSIONS", "Announce", "Box", "Error", "HalfPath", "Message", "NodeBatch",
           "PlanRequest", "PlanResult", "ProtocolError", "RobotCommand", "RobotStatus", "Termination", "decode", "encode"]
