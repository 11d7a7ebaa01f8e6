"""Which ``Host`` headers the viewer answers: its own names, so DNS rebinding gets nothing.

A rebinding page makes the browser send the page's own domain name in ``Host`` while the
connection goes to 127.0.0.1. The viewer therefore answers only ``localhost``, the loopback
addresses and the name it was bound to (``--host``). Bound to every interface (``0.0.0.0``, to
show the page to others), it also answers this machine's host names and any IP address written
as such: a rebinding attack needs a domain name of its own, never a bare address.
"""

from __future__ import annotations

import ipaddress
import socket

_LOOPBACK = frozenset({"localhost", "127.0.0.1", "::1"})
_WILDCARD = frozenset({"0.0.0.0", "::"})


def allowed_hosts(bound: str) -> frozenset[str]:
    """The host names (lower case, no port) a server bound to ``bound`` answers."""
    bound = bound.strip("[]").lower() or "0.0.0.0"  # "" binds every interface too
    names = set(_LOOPBACK) | {bound}
    if bound in _WILDCARD:  # kept in the set: it marks that any bare IP address is answered
        for name in (socket.gethostname(), socket.getfqdn()):
            names.add(name.lower())
    return frozenset(names)


def _split_port(header: str) -> str:
    """``name``, ``name:port``, ``[v6]`` or ``[v6]:port`` -> the bare name or address."""
    if header.startswith("["):
        return header[1:].partition("]")[0]
    name, _, port = header.rpartition(":") if header.count(":") == 1 else (header, "", "")
    if port and not port.isdigit():
        return header  # not a port: compared whole, so it matches no name
    return name


def host_is_allowed(header: str | None, allowed: frozenset[str]) -> bool:
    """True when ``header`` (the request's Host, possibly with a port) names this server."""
    if not header:
        return False  # every browser sends Host; a request without one is not from a page
    name = _split_port(header.strip()).rstrip(".").lower()
    if name in allowed:
        return True
    if name in _WILDCARD or allowed.isdisjoint(_WILDCARD):
        return False
    try:
        ipaddress.ip_address(name)
    except ValueError:
        return False
    return True
