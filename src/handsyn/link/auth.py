"""Who may talk to the robot: the shared token, and the rule that a robot reachable off this machine needs one."""
from __future__ import annotations

import hmac
import ipaddress
import socket
from typing import Any

from handsyn.errors import InputError, excerpt

__all__ = ["token_matches", "is_loopback_host", "check_host_name", "check_bind"]


def token_matches(expected: str, given: Any) -> bool:
    """Constant-time comparison of a client's ``token`` with the server's (any non-string never matches)."""
    if not isinstance(given, str):
        return False
    # surrogatepass: a JSON string may hold any code point; it must compare, never raise
    return hmac.compare_digest(given.encode("utf-8", "surrogatepass"), expected.encode("utf-8", "surrogatepass"))


def _is_loopback_ip(text: str) -> bool | None:
    """True/False for an IP literal, None for a name."""
    try:
        ip = ipaddress.ip_address(text.split("%", 1)[0])  # drop an IPv6 zone index (fe80::1%eth0)
    except ValueError:
        return None
    if isinstance(ip, ipaddress.IPv6Address) and ip.ipv4_mapped is not None:
        ip = ip.ipv4_mapped  # ::ffff:127.0.0.1 is loopback too (Python < 3.13 says otherwise)
    return ip.is_loopback


def is_loopback_host(host: str | None) -> bool:
    """Whether binding ``host`` keeps the server on this machine.

    ``None`` and ``""`` mean every interface (not loopback). An IP literal is checked directly (``127.0.0.0/8``,
    ``::1``); a name such as ``localhost`` is resolved and counts only when every address it resolves to is.
    """
    if not host:
        return False
    literal = _is_loopback_ip(host)
    if literal is not None:
        return literal
    try:
        infos = socket.getaddrinfo(host, None, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError, ValueError):
        # not resolvable, or not a host name at all (an IDNA label over 63 characters, an empty label, a NUL):
        # binding will fail with its own error; do not call it safe
        return False
    return bool(infos) and all(_is_loopback_ip(str(info[4][0])) for info in infos)


def check_host_name(host: str | None) -> None:
    """Raise :class:`InputError` naming ``host`` when it cannot be a bind address (an IP literal or a host name).

    ``None`` / ``""`` (every interface) pass. A name must encode as IDNA: labels of 1-63 characters, 253 in all,
    no NUL or unpaired surrogate.
    """
    if not host or _is_loopback_ip(host) is not None:
        return
    shown = excerpt(host)
    if "\x00" in host:
        raise InputError(f"host {shown} is not a host name or an IP address: it holds a NUL character")
    try:
        host.rstrip(".").encode("idna")
    except (UnicodeError, ValueError) as e:
        raise InputError(f"host {shown} is not a host name or an IP address ({e})") from None


def check_bind(host: str | None, token: str | None, insecure: bool = False, robot: str = "the robot") -> bool:
    """Refuse to expose a robot to the network without a token.

    Parameters
    ----------
    host : str or None
        The bind address.
    token : str or None
        The shared token the server will require.
    insecure : bool
        Allow a non-loopback bind without a token anyway.
    robot : str
        Name used in messages.

    Returns
    -------
    bool
        True when the bind is reachable from other machines.

    Raises
    ------
    InputError
        ``host`` is not a host name or IP address; or it is not a loopback address, no token is set and
        ``insecure`` is False.
    """
    check_host_name(host)
    exposed = not is_loopback_host(host)
    if exposed and not token and not insecure:
        raise InputError(
            f"refusing to serve robot {robot} on {host or 'every interface'} without a token: it is not a loopback "
            f"address, so anyone on the network could command the robot; set a token (--token or "
            f"$HANDSYN_LINK_TOKEN) or pass --insecure (insecure=True) on a trusted network")
    return exposed
