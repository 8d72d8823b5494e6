"""The stations' transport: a Zenoh session over QUIC with mutual TLS, and the key expressions they use.

Zenoh (eclipse-zenoh, the ``[net]`` extra) gives peer-to-peer pub/sub with no server on a LAN and routers
for other networks. Over ``quic/`` every link is TLS 1.3 with both sides' certificates checked against
the stations' own CA (``telearm keys``); ``mixed_rel=1`` carries best-effort samples in QUIC datagrams, so
a lost packet costs only that frame instead of stalling the ones behind it (the newest frame is what
matters), while Zenoh's own handshake stays on a reliable QUIC stream. Multicast scouting is off: a
station talks only to the endpoints it is given.

A process forked after a Zenoh session exists hangs; start child processes with ``subprocess`` or
``multiprocessing`` in 'spawn' mode.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from telearm.errors import ExtraMissingError, TelearmError
from telearm.net.keys import station_files

#: Port the robot station listens on by default (Zenoh's own default port).
DEFAULT_PORT = 7447
#: Endpoint options every station uses: best-effort traffic in QUIC datagrams, the handshake on a stream.
ENDPOINT_OPTIONS = "mixed_rel=1"
HINT = "the network stations need the [net] extra: pip install 'telearm[net]'"


class NetSetupError(TelearmError, ValueError):
    """A station that cannot be set up: missing keys, a bad endpoint, a session that cannot open."""


def _zenoh() -> Any:
    try:
        import zenoh
    except ImportError:
        raise ExtraMissingError(HINT) from None
    return zenoh


def arm_key(robot_name: str) -> str:
    """Where the operator publishes arm frames for the robot called ``robot_name``."""
    return f"telearm/{robot_name}/arm"


def state_key(robot_name: str) -> str:
    """Where that robot publishes its state."""
    return f"telearm/{robot_name}/state"


def endpoint(spec: str) -> str:
    """A Zenoh endpoint from ``host:port`` or ``quic/host:port`` (the stations speak QUIC only).

    >>> endpoint("127.0.0.1:7447")
    'quic/127.0.0.1:7447?mixed_rel=1'
    """
    proto, sep, rest = spec.partition("/")
    if not sep:
        proto, rest = "quic", spec
    if proto != "quic":
        raise NetSetupError(f"endpoint {spec!r}: the stations speak quic/ only (TLS 1.3 with both certificates)")
    addr, _, options = rest.partition("?")
    host, colon, port = addr.rpartition(":")
    if not colon or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise NetSetupError(f"endpoint {spec!r}: expected host:port, e.g. 127.0.0.1:{DEFAULT_PORT}")
    opts = [o for o in options.split(";") if o and not o.startswith("mixed_rel=")]
    return f"quic/{addr}?{';'.join([ENDPOINT_OPTIONS, *opts])}"


@dataclass(frozen=True)
class NetConfig:
    """How one station joins the network: its role, its key folder, where it listens and connects."""

    role: str  # "operator" or "robot": which certificate of ``keys`` it presents
    keys: Path
    listen: tuple[str, ...] = ()
    connect: tuple[str, ...] = ()
    mode: str = "peer"  # "client" to go through a Zenoh router only


def zenoh_config(cfg: NetConfig) -> Any:
    """The Zenoh configuration of ``cfg``: QUIC endpoints, mutual TLS, no multicast scouting."""
    zenoh = _zenoh()
    files = station_files(cfg.keys, cfg.role)
    for f in (files.ca, files.certificate, files.private_key):
        if not f.is_file():
            raise NetSetupError(f"{f}: missing; make the keys with: telearm keys --out {cfg.keys}")
    if not cfg.listen and not cfg.connect:
        raise NetSetupError("a station needs at least one --listen or --connect endpoint")
    if cfg.mode not in ("peer", "client"):
        raise NetSetupError(f"mode must be peer or client, got {cfg.mode!r}")
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps(cfg.mode))
    c.insert_json5("listen/endpoints", json.dumps([endpoint(e) for e in cfg.listen]))
    c.insert_json5("connect/endpoints", json.dumps([endpoint(e) for e in cfg.connect]))
    c.insert_json5("scouting/multicast/enabled", "false")
    tls = {
        "root_ca_certificate": str(files.ca),
        "enable_mtls": True,
        "verify_name_on_connect": True,
        "listen_private_key": str(files.private_key),
        "listen_certificate": str(files.certificate),
        "connect_private_key": str(files.private_key),
        "connect_certificate": str(files.certificate),
    }
    c.insert_json5("transport/link/tls", json.dumps(tls))
    return c


def open_session(cfg: NetConfig) -> Any:
    """An open Zenoh session for ``cfg`` (close it when done). Connecting goes on in the background."""
    zenoh = _zenoh()
    try:
        return zenoh.open(zenoh_config(cfg))
    except zenoh.ZError as e:
        raise NetSetupError(f"cannot open the {cfg.role} station's network session: {e}") from None


def best_effort_publisher(session: Any, key: str) -> Any:
    """A publisher for frames where only the newest counts: best effort, dropped rather than queued."""
    zenoh = _zenoh()
    return session.declare_publisher(
        key,
        congestion_control=zenoh.CongestionControl.DROP,
        reliability=zenoh.Reliability.BEST_EFFORT,
        priority=zenoh.Priority.INTERACTIVE_HIGH,
        express=True,
    )
