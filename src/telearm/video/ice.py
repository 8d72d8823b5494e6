"""Which local addresses the camera channel's ICE may offer, and no STUN or TURN server unless given.

aiortc asks a public STUN server by default and aioice offers every interface's address except loopback;
a station must offer only what it was told to (on one machine: loopback only). aioice has no setting for
its host addresses, so :func:`use_addresses` replaces its one lookup function, for the whole process.
"""

from __future__ import annotations

import ipaddress
from collections.abc import Iterable
from typing import Any

from telearm.errors import ParameterError
from telearm.video.extra import require


def is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def default_addresses(endpoints: Iterable[str]) -> tuple[str, ...] | None:
    """Loopback only when every Zenoh endpoint (``host:port``) is on loopback; otherwise None (every
    interface, as aioice chooses)."""
    hosts = [e.rpartition("/")[2].partition("?")[0].rpartition(":")[0] for e in endpoints]
    if hosts and all(is_loopback(h) for h in hosts):
        return ("127.0.0.1",)
    return None


def use_addresses(addresses: tuple[str, ...] | None) -> None:
    """Offer only ``addresses`` as host candidates from now on (None: aioice's own choice)."""
    ice = require("aioice.ice")
    original = getattr(ice, "_telearm_original_get_host_addresses", None)
    if original is None:
        original = ice.get_host_addresses
        ice._telearm_original_get_host_addresses = original
    if addresses is None:
        ice.get_host_addresses = original
        return
    for a in addresses:  # a name here would fail inside ICE, much later and less clearly
        try:
            ipaddress.ip_address(a)
        except ValueError:
            raise ParameterError(f"video address {a!r}: expected an IP address, e.g. 127.0.0.1") from None
    chosen = list(addresses)

    def get_host_addresses(use_ipv4: bool, use_ipv6: bool) -> list[str]:
        return [a for a in chosen if (use_ipv4 if ipaddress.ip_address(a).version == 4 else use_ipv6)]

    ice.get_host_addresses = get_host_addresses


def configuration(ice_servers: Iterable[str] = ()) -> Any:
    """An ``RTCConfiguration`` with exactly ``ice_servers`` (``stun:host:port`` URLs), none by default."""
    aiortc = require()
    return aiortc.RTCConfiguration(iceServers=[aiortc.RTCIceServer(u) for u in ice_servers])
