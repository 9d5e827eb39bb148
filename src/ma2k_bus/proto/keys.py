"""Every Zenoh key expression the system uses, built here and nowhere else.

All keys live under a *prefix* (default ``ma2k``; a deployment may choose another so that
several systems share one router). Per-plan keys carry the session id, so concurrent plans
on one bus never see each other's messages::

    <prefix>/searcher/<id>                  liveliness token of an up searcher
    <prefix>/searcher/<id>/request          queryable: a PlanRequest, answered ok or Error
    <prefix>/searcher/<id>/status           queryable: the searcher's Announce
    <prefix>/robot/<id>                     liveliness token of the daemon owning that robot
    <prefix>/robot/<id>/command             queryable: a RobotCommand, answered RobotStatus or Error
    <prefix>/robot/<id>/hold                queryable: hold and stop alone, on a session of their own
    <prefix>/robot/<id>/status              the daemon's RobotStatus stream
    <prefix>/robot/<id>/commander/<name>    liveliness of a client commanding that robot
    <prefix>/session/<session>/batch/<role> node batches (tag 1) from that role
    <prefix>/session/<session>/term/<role>  termination (tag 2) from that role
    <prefix>/session/<session>/half/<role>  half path (tag 0) from that role to the parent
    <prefix>/session/<session>/request/<role> the PlanRequest sent to that role (for recorders)
    <prefix>/session/<session>/ready/<role> liveliness: that role subscribed and waiting
    <prefix>/session/<session>/result       the PlanResult, from the parent
    <prefix>/session/<session>/parent       liveliness of the parent running the plan

Passing :data:`ANY` for an id or a role gives the key expression that matches every
one (what the secure profile's access control is written in); no other value may hold a
wildcard, so a key built from a command-line or wire value names exactly one thing.
"""

from __future__ import annotations

from typing import Final

from ma2k_bus.proto.messages import _ID, ROLES, ProtocolError, _check_id

DEFAULT_PREFIX: Final = "ma2k"


class _Any(str):
    """The type of :data:`ANY`: told apart by identity, never by its text."""


#: Stands for every id (or role) in a key: ``keys.batch(keys.ANY, keys.ANY)`` is
#: ``ma2k/session/*/batch/*``.
ANY: Final = _Any("*")


def _chunk(name: str, value: str) -> str:
    if value is ANY:
        return value
    _check_id(name, value)
    return value


def _prefix(prefix: str) -> str:
    parts = prefix.split("/") if isinstance(prefix, str) else [""]
    if not all(_ID.fullmatch(p) for p in parts):
        raise ProtocolError(f"key prefix {prefix!r} must be /-separated chunks of [A-Za-z0-9._-]",
                            field="prefix")
    return prefix


def _role(role: str) -> str:
    if role is not ANY and role not in ROLES:
        raise ProtocolError(f"role must be X or Y, not {role!r}", field="role")
    return role


def searcher_token(searcher: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{_prefix(prefix)}/searcher/{_chunk('searcher', searcher)}"


def searchers(prefix: str = DEFAULT_PREFIX) -> str:
    """Matches every searcher's liveliness token."""
    return f"{_prefix(prefix)}/searcher/*"


def searcher_request(searcher: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{searcher_token(searcher, prefix)}/request"


def searcher_status(searcher: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{searcher_token(searcher, prefix)}/status"


def robot_token(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    """Liveliness token of the daemon that owns robot ``robot`` (one per robot)."""
    return f"{_prefix(prefix)}/robot/{_chunk('robot', robot)}"


def robot_command(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{robot_token(robot, prefix)}/command"


def robot_hold(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    """Where ``hold`` and ``stop`` go: the daemon serves it on a Zenoh session (a link) of
    its own, so a flood of other commands queued on the command key's link delays them not."""
    return f"{robot_token(robot, prefix)}/hold"


def robot_status(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{robot_token(robot, prefix)}/status"


def robot_commander(robot: str, name: str, prefix: str = DEFAULT_PREFIX) -> str:
    """Liveliness token of a client commanding ``robot``: the daemon holds the arm when
    the token of a running command's commander goes."""
    return f"{robot_token(robot, prefix)}/commander/{_chunk('commander', name)}"


def robot_commanders(robot: str, prefix: str = DEFAULT_PREFIX) -> str:
    """Matches every commander token of ``robot`` (what its daemon watches)."""
    return robot_commander(robot, ANY, prefix)


def session_root(session: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{_prefix(prefix)}/session/{_chunk('session', session)}"


def batch(session: str, role: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{session_root(session, prefix)}/batch/{_role(role)}"


def term(session: str, role: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{session_root(session, prefix)}/term/{_role(role)}"


def half(session: str, role: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{session_root(session, prefix)}/half/{_role(role)}"


def request(session: str, role: str, prefix: str = DEFAULT_PREFIX) -> str:
    """Where the parent also publishes each role's request, for recorders and replays."""
    return f"{session_root(session, prefix)}/request/{_role(role)}"


def result(session: str, prefix: str = DEFAULT_PREFIX) -> str:
    """Where the parent publishes the plan's result."""
    return f"{session_root(session, prefix)}/result"


def ready(session: str, role: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{session_root(session, prefix)}/ready/{_role(role)}"


def parent(session: str, prefix: str = DEFAULT_PREFIX) -> str:
    return f"{session_root(session, prefix)}/parent"


def everything(prefix: str = DEFAULT_PREFIX) -> str:
    """Matches every key of the system (what a recorder subscribes to)."""
    return f"{_prefix(prefix)}/**"
