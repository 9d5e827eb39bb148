"""The secure profile: mutual TLS with a certificate per role, and the router's access
control, which lets each role do what it needs on the system's keys and nothing more.

Every link is TLS, and both ends show a certificate signed by the deployment's own CA
(:mod:`ma2k_bus.bus.credentials`): a process without one cannot join. The router then
tells the roles apart by their certificates' common names, denies by default, and
allows (keys from :mod:`ma2k_bus.proto.keys`, ``*`` any id or role):

========  ======================================================================
parent    query searchers (status, request) and robots (command); publish session
          requests and results; subscribe to half paths and robot status; tokens:
          its session's parent token and robot commander tokens; watch searchers'
          and robots' tokens
searcher  serve its status and request queryables and reply on them; publish
          batches, terminations and half paths; subscribe to batches and
          terminations; tokens: its own and its session's ready token; watch
          session tokens; ask whether its id is taken
robotd    serve robot command queryables and reply on them; publish robot status;
          token: its own; watch commander tokens; ask whether its id is taken
observer  subscribe to everything, receive every sample (``ma2k record``)
========  ======================================================================

A rule covers both directions as the router sees them: what a role sends (*ingress*)
and what the router hands it (*egress*): a searcher receives batches and queries, never
robot commands. A message that no rule allows vanishes at the router without a word to
its sender; the receiving side is where a test sees it. The tables are :data:`GRANTS`;
:func:`access_control` turns them into Zenoh's ``access_control`` section.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

from ma2k_bus.bus.session import BusOptions
from ma2k_bus.bus.credentials import CA_FILE, ROLES, certificate_file, common_name, key_file, make_credentials
from ma2k_bus.errors import ConfigError
from ma2k_bus.proto import keys

A: Final = keys.ANY

#: Which role each command joins the bus as.
COMMAND_ROLES: Final = {"router": "router", "plan": "parent", "searcher": "searcher", "robotd": "robotd",
                        "record": "observer", "bench": "searcher"}


@dataclass(frozen=True)
class Grant:
    """``role`` may have these ``messages`` on these key expressions, in ``flow``:
    "ingress" (the role sends them) or "egress" (the router hands them to the role)."""

    role: str
    flow: str
    messages: tuple[str, ...]
    key_exprs: tuple[str, ...]


def grants(prefix: str = keys.DEFAULT_PREFIX) -> list[Grant]:
    """What each role may do on the keys of the system under ``prefix``."""
    p = prefix
    searcher_queries = (keys.searcher_status(A, p), keys.searcher_request(A, p))
    robot_queries = (keys.robot_command(A, p), keys.robot_hold(A, p))
    session_tokens = (keys.ready(A, A, p), keys.parent(A, p))
    peer_stream = (keys.batch(A, A, p), keys.term(A, A, p))
    return [
        # the parent: ma2k plan (and its --execute)
        Grant("parent", "ingress", ("query",), searcher_queries + robot_queries),
        Grant("parent", "egress", ("reply",), searcher_queries + robot_queries),
        Grant("parent", "ingress", ("put",), (keys.request(A, A, p), keys.result(A, p))),
        # a publisher learns of the subscribers it serves, else it sends them nothing; a
        # recorder's subscription (all the keys) is among them
        Grant("parent", "egress", ("declare_subscriber",), (keys.everything(p),)),
        Grant("parent", "ingress", ("declare_subscriber",), (keys.half(A, A, p), keys.robot_status(A, p))),
        Grant("parent", "egress", ("put",), (keys.half(A, A, p), keys.robot_status(A, p))),
        Grant("parent", "ingress", ("liveliness_token",), (keys.parent(A, p), keys.robot_commanders(A, p))),
        Grant("parent", "ingress", ("declare_liveliness_subscriber", "liveliness_query"),
              (keys.searchers(p), keys.robot_token(A, p))),
        Grant("parent", "egress", ("liveliness_token",), (keys.searchers(p), keys.robot_token(A, p))),
        # a searcher
        Grant("searcher", "ingress", ("declare_queryable", "reply"), searcher_queries),
        Grant("searcher", "egress", ("query",), searcher_queries),
        Grant("searcher", "ingress", ("put",), peer_stream + (keys.half(A, A, p),)),
        Grant("searcher", "egress", ("declare_subscriber",), (keys.everything(p),)),
        Grant("searcher", "ingress", ("declare_subscriber",), peer_stream),
        Grant("searcher", "egress", ("put",), peer_stream),
        Grant("searcher", "ingress", ("liveliness_token",), (keys.searchers(p), keys.ready(A, A, p))),
        Grant("searcher", "ingress", ("liveliness_query",), (keys.searchers(p),)),
        Grant("searcher", "ingress", ("declare_liveliness_subscriber",), (f"{keys.session_root(A, p)}/**",)),
        Grant("searcher", "egress", ("liveliness_token",), (keys.searchers(p),) + session_tokens),
        # the robot daemon
        Grant("robotd", "ingress", ("declare_queryable", "reply"), robot_queries),
        Grant("robotd", "egress", ("query",), robot_queries),
        Grant("robotd", "ingress", ("put",), (keys.robot_status(A, p),)),
        Grant("robotd", "egress", ("declare_subscriber",), (keys.everything(p),)),
        Grant("robotd", "ingress", ("liveliness_token", "liveliness_query"), (keys.robot_token(A, p),)),
        Grant("robotd", "ingress", ("declare_liveliness_subscriber",), (keys.robot_commanders(A, p),)),
        Grant("robotd", "egress", ("liveliness_token",), (keys.robot_token(A, p), keys.robot_commanders(A, p))),
        # the observer: ma2k record
        Grant("observer", "ingress", ("declare_subscriber",), (keys.everything(p),)),
        Grant("observer", "egress", ("put",), (keys.everything(p),)),
    ]


def access_control(prefix: str = keys.DEFAULT_PREFIX) -> dict[str, Any]:
    """The router's ``access_control`` section: deny by default, :func:`grants` allowed,
    each role a subject by its certificate's common name."""
    rules, policies = [], []
    client_roles = [r for r in ROLES if r != "router"]
    for role in client_roles:
        ids = []
        for g in (g for g in grants(prefix) if g.role == role):
            rule_id = f"{role} {'sends' if g.flow == 'ingress' else 'receives'} {', '.join(g.messages)}"
            if rule_id in ids:
                raise AssertionError(f"two grants of {role} would share the rule id {rule_id!r}: join them")
            rules.append({"id": rule_id, "permission": "allow", "flows": [g.flow], "messages": list(g.messages),
                          "key_exprs": list(g.key_exprs)})
            ids.append(rule_id)
        policies.append({"id": role, "rules": ids, "subjects": [role]})
    return {"enabled": True, "default_permission": "deny", "rules": rules,
            "subjects": [{"id": r, "cert_common_names": [common_name(r)]} for r in client_roles],
            "policies": policies}


def publisher_role(key: str, prefix: str = keys.DEFAULT_PREFIX) -> str | None:
    """The role allowed to publish on ``key`` (what ``ma2k replay --secure`` publishes a
    recorded sample as), None when no role may."""
    import zenoh
    target = zenoh.KeyExpr(key)
    for g in grants(prefix):
        if g.flow == "ingress" and "put" in g.messages and any(zenoh.KeyExpr(k).includes(target)
                                                               for k in g.key_exprs):
            return g.role
    return None


DEFAULT_ENDPOINT: Final = "tls/127.0.0.1:7447"
PORT: Final = 7447


def check_endpoints(endpoints: Sequence[str], option: str) -> None:
    """:class:`ConfigError` unless every endpoint is TLS: a plain TCP link would carry no
    certificate, so the router could not tell who is there."""
    for ep in endpoints:
        if not ep.startswith("tls/"):
            raise ConfigError(f"with --secure every endpoint is TLS: {option} {ep} should be "
                              f"tls/{ep.partition('/')[2] or 'HOST:PORT'}")


def role_files(folder: str | Path, role: str) -> tuple[Path, Path, Path]:
    """The CA certificate, ``role``'s certificate and its key in ``folder``;
    :class:`ConfigError` naming the first one missing."""
    out = (Path(folder) / CA_FILE, certificate_file(folder, role), key_file(folder, role))
    for path in out:
        if not path.is_file():
            raise ConfigError(f"--secure {folder}: no {path.name} there (make the credentials with "
                              f"`ma2k certs --out {folder}`; a {role} needs {', '.join(p.name for p in out)})")
    return out


def settings(folder: str | Path, role: str, *, prefix: str = keys.DEFAULT_PREFIX,
             check: bool = True) -> dict[str, Any]:
    """The Zenoh settings (``path: value``) that make a process of ``role`` join the bus
    under the secure profile with the credentials in ``folder``: for the router, a TLS
    listener that demands client certificates, and the access control; for every other
    role, a TLS client that shows its certificate. With ``check`` (the default) the files
    must be there (:class:`ConfigError` naming the first missing)."""
    if role not in ROLES:
        raise ConfigError(f"no role {role!r} in the secure profile (roles: {', '.join(ROLES)})")
    if check:
        files = tuple(str(p.resolve()) for p in role_files(folder, role))
    else:
        files = (str(Path(folder) / CA_FILE), str(certificate_file(folder, role)), str(key_file(folder, role)))
    ca, cert, key = files
    tls = "transport/link/tls"
    out: dict[str, Any] = {f"{tls}/root_ca_certificate": ca, f"{tls}/enable_mtls": True}
    if role == "router":
        out.update({f"{tls}/listen_private_key": key, f"{tls}/listen_certificate": cert,
                    f"{tls}/close_link_on_expiration": True,
                    "transport/link/protocols": ["tls"], "access_control": access_control(prefix)})
    else:
        out.update({f"{tls}/connect_private_key": key, f"{tls}/connect_certificate": cert})
    return out


def bus_options(folder: str | Path, role: str, *, prefix: str = keys.DEFAULT_PREFIX,
                connect: Sequence[str] = (), listen: Sequence[str] = (), config_file: str | None = None,
                connect_timeout_s: float | None = None) -> BusOptions:
    """How a process of ``role`` joins the bus under the secure profile: TLS endpoints
    only (the router listens, and every other process connects, on
    ``tls/127.0.0.1:7447`` unless told otherwise or ``config_file`` says), the
    credentials in ``folder``, the settings applied over ``config_file`` if any."""
    check_endpoints(connect, "--connect")
    check_endpoints(listen, "--listen")
    router = role == "router"
    if not config_file:
        if router and not listen:
            listen = (DEFAULT_ENDPOINT,)
        if not router and not connect:
            connect = (DEFAULT_ENDPOINT,)
    return BusOptions(connect=tuple(connect), listen=tuple(listen), config_file=config_file,
                      mode="router" if router else "client", connect_timeout_s=connect_timeout_s,
                      extra=settings(folder, role, prefix=prefix))


def embedded_router(folder: str | Path | None, *, prefix: str = keys.DEFAULT_PREFIX) -> tuple[str, BusOptions]:
    """A free loopback endpoint and the options of a router listening on it (one this
    process runs for its children): the secure profile's with the credentials in
    ``folder``, plain TCP without."""
    from ma2k_bus.bus.session import free_tcp_endpoint
    endpoint = free_tcp_endpoint()
    if folder is None:
        return endpoint, BusOptions(mode="router", listen=(endpoint,))
    endpoint = "tls/" + endpoint.partition("/")[2]
    return endpoint, bus_options(folder, "router", prefix=prefix, listen=(endpoint,))


def _host_port(host: str, port: int) -> str:
    return f"[{host}]:{port}" if ":" in host else f"{host}:{port}"


def json5(folder: str | Path, role: str, *, prefix: str = keys.DEFAULT_PREFIX,
          router_host: str = "ROUTER_HOST", check: bool = True) -> str:
    """A whole Zenoh configuration file for ``role`` in the secure profile (what
    ``--secure`` amounts to), for ``zenohd -c`` or ``--config``: the router listens on
    TLS port 7447 of every address, the others connect to ``router_host`` there."""
    tree: dict[str, Any] = {"mode": "router" if role == "router" else "client"}
    if role == "router":
        tree["listen"] = {"endpoints": [f"tls/0.0.0.0:{PORT}"]}
    else:
        tree["connect"] = {"endpoints": [f"tls/{_host_port(router_host, PORT)}"], "timeout_ms": -1,
                           "exit_on_failure": False,
                           "retry": {"period_init_ms": 100, "period_max_ms": 500, "period_increase_factor": 2}}
    tree["scouting"] = {"multicast": {"enabled": False}, "gossip": {"enabled": False}}
    tree["transport"] = {"link": {"tx": {"lease": 3000}}}
    for path, value in settings(folder, role, prefix=prefix, check=check).items():
        node = tree
        *parents, leaf = path.split("/")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    head = (f"// Zenoh configuration of the ma2k {role} in the secure profile, written by\n"
            f"// `ma2k certs --out {folder}` beside the credentials it names (deploy/README.md).\n")
    return head + _dump(tree) + "\n"


def _dump(value: Any, depth: int = 0) -> str:
    """JSON (valid json5) with one key per line and lists of plain values on one line."""
    pad, inner = "  " * depth, "  " * (depth + 1)
    if isinstance(value, dict):
        items = [f"{inner}{json.dumps(k)}: {_dump(v, depth + 1)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + f"\n{pad}}}"
    if isinstance(value, list) and any(isinstance(v, (dict, list)) for v in value):
        return "[\n" + ",\n".join(inner + _dump(v, depth + 1) for v in value) + f"\n{pad}]"
    return json.dumps(value)


def config_file(folder: str | Path, role: str) -> Path:
    """Where ``ma2k certs`` writes ``role``'s Zenoh configuration in ``folder``."""
    return Path(folder) / f"zenoh-{role}.json5"


def write_profile(folder: str | Path, *, hosts: Sequence[str], days: int, force: bool = False,
                  prefix: str = keys.DEFAULT_PREFIX) -> list[Path]:
    """``ma2k certs``: the credentials (:func:`~ma2k_bus.bus.credentials.make_credentials`)
    and, beside them, each role's Zenoh configuration naming them (the clients' connect
    to the first of ``hosts``). The files written; :class:`ConfigError` as
    ``make_credentials`` raises it, before anything is written."""
    configs = [config_file(folder, role) for role in ROLES]
    written = make_credentials(folder, hosts=hosts, days=days, force=force, also=configs)
    router_host = hosts[0]
    for role, path in zip(ROLES, configs):
        path.write_text(json5(folder, role, prefix=prefix, router_host=router_host))
        written.append(path)
    return written


class RoleSessions:
    """One bus session per role, each with that role's credentials: what ``ma2k replay
    --secure`` publishes through, each key as the role allowed to publish it. Every
    session is opened at once (and every key's role judged) so that a missing credential
    is reported before anything is published; closed on :meth:`close`."""

    def __init__(self, folder: str | Path, replayed: set[str], *, prefix: str = keys.DEFAULT_PREFIX,
                 connect: Sequence[str] = (), config_file: str | None = None,
                 connect_timeout_s: float | None = None) -> None:
        from ma2k_bus.bus.session import open_session
        self._role: dict[str, str] = {}
        for key in sorted(replayed):
            role = publisher_role(key, prefix)
            if role is None:
                raise ConfigError(f"no role of the secure profile may publish on {key}: leave it out with --keys")
            self._role[key] = role
        options = {role: bus_options(folder, role, prefix=prefix, connect=connect, config_file=config_file,
                                     connect_timeout_s=connect_timeout_s) for role in sorted(set(self._role.values()))}
        self._sessions: dict[str, Any] = {}
        try:
            for role, opts in options.items():
                self._sessions[role] = open_session(opts)
        except BaseException:
            self.close()
            raise

    def __call__(self, key: str) -> Any:
        return self._sessions[self._role[key]]

    def close(self) -> None:
        for session in self._sessions.values():
            session.close()
        self._sessions.clear()


#: The shipped profile (deploy/secure/): the configurations ``ma2k certs`` writes for
#: credentials kept in this folder.
SHIPPED_FOLDER: Final = "/etc/ma2k/credentials"


def shipped(role: str) -> str:
    """The text of deploy/secure/zenoh-<role>.json5."""
    return json5(SHIPPED_FOLDER, role, check=False)


if __name__ == "__main__":  # python -m ma2k_bus.bus.secure deploy/secure: write the shipped profile
    import sys
    for r in ROLES:
        config_file(sys.argv[1], r).write_text(shipped(r))
