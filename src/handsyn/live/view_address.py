"""Where the live view listens: ``[HOST:]PORT`` parsed and checked, and who may open it off this machine.

The view binds 127.0.0.1 unless told otherwise. A host that is not loopback needs a token: a browser off this machine
opens ``http://HOST:PORT/?token=TOKEN`` once (the page then keeps it in a cookie for its WebSocket); a request from
loopback needs none (:func:`request_allowed`).
"""
from __future__ import annotations

import errno
import re
import socket
from dataclasses import dataclass
from urllib.parse import parse_qs, unquote, urlsplit

from handsyn.errors import InputError, excerpt
from handsyn.link.auth import is_loopback_host, token_matches

__all__ = ["ViewAddress", "parse_view_address", "check_view_bind", "check_port_free", "request_allowed",
           "TOKEN_COOKIE", "VIEW_TOKEN_ENV", "DEFAULT_HOST", "DEFAULT_PORT"]

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 8080
VIEW_TOKEN_ENV = "HANDSYN_VIEW_TOKEN"
TOKEN_COOKIE = "handsyn_view_token"
_HOST_RE = re.compile(r"^[A-Za-z0-9.\-_]{1,253}$")


@dataclass(frozen=True)
class ViewAddress:
    """A parsed ``[HOST:]PORT``: ``host`` (an IP literal or a name), ``port`` (1-65535)."""

    host: str
    port: int

    @property
    def loopback(self) -> bool:
        return is_loopback_host(self.host)

    def url(self, token: str | None = None) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        if host in ("0.0.0.0", "[::]"):
            host = "127.0.0.1" if host == "0.0.0.0" else "[::1]"
        return f"http://{host}:{self.port}/" + (f"?token={token}" if token and not self.loopback else "")


def parse_view_address(text: object, what: str = "--view") -> ViewAddress:
    """``PORT``, ``HOST:PORT`` or ``[IPV6]:PORT`` -> :class:`ViewAddress` (host 127.0.0.1 when not given).

    Raises
    ------
    InputError
        Not of that form, a port outside 1-65535, or a host that is no IP literal or DNS name.
    """
    if not isinstance(text, str):
        raise InputError(f"{what}: expected [HOST:]PORT, got {type(text).__name__}")
    s = text.strip()
    usage = f"{what} {excerpt(text)}: expected [HOST:]PORT, e.g. 8080, 127.0.0.1:8080 or [::1]:8080"
    if s.startswith("["):
        close = s.find("]")
        if close < 0 or s[close + 1:close + 2] != ":":
            raise InputError(usage)
        host, port_text = s[1:close], s[close + 2:]
        if not host or not _is_ipv6(host):
            raise InputError(f"{what} {excerpt(text)}: {excerpt(host)} is not an IPv6 address")
    elif ":" in s:
        host, _, port_text = s.rpartition(":")
        if ":" in host:
            raise InputError(f"{usage} (put an IPv6 address in brackets)")
        if not _HOST_RE.match(host) or not all(0 < len(label) <= 63 for label in host.split(".")):
            raise InputError(f"{what} {excerpt(text)}: {excerpt(host)} is not a host name or address")
    else:
        host, port_text = DEFAULT_HOST, s
    if not port_text.isascii() or not port_text.isdigit() or len(port_text) > 5:
        raise InputError(usage)
    port = int(port_text)
    if not 1 <= port <= 65535:
        raise InputError(f"{what} {excerpt(text)}: port {port} is outside 1-65535")
    return ViewAddress(host, port)


def _is_ipv6(text: str) -> bool:
    try:
        socket.inet_pton(socket.AF_INET6, text.split("%", 1)[0])
        return True
    except (OSError, ValueError):
        return False


def check_view_bind(address: ViewAddress, token: str | None, what: str = "--view") -> None:
    """Refuse a view reachable off this machine without a token (:data:`VIEW_TOKEN_ENV` or ``--view-token``)."""
    if token is not None and not token.strip():
        raise InputError(f"{what}: the view token is empty")
    if not address.loopback and not token:
        raise InputError(
            f"{what} {address.host}:{address.port}: {address.host} is not a loopback address, so anyone on the "
            f"network could watch the robot: set a token (--view-token TOKEN or ${VIEW_TOKEN_ENV}); browsers then "
            f"open http://{address.host}:{address.port}/?token=TOKEN")


def check_port_free(address: ViewAddress, what: str = "--view") -> None:
    """Bind and release ``address`` once, so a busy port or a host this machine does not have is one clear error
    before the run starts (the view's server would otherwise move to the next free port)."""
    try:
        infos = socket.getaddrinfo(address.host, address.port, type=socket.SOCK_STREAM)
    except (OSError, UnicodeError) as exc:
        raise InputError(f"{what} {address.host}:{address.port}: cannot resolve {address.host!r} ({exc})") from None
    family, _, _, _, sockaddr = infos[0]
    s = socket.socket(family, socket.SOCK_STREAM)
    try:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)   # as the server sets it: TIME_WAIT is no conflict
        s.bind(sockaddr)
    except OSError as exc:
        why = {errno.EADDRINUSE: "the port is in use (another view or program listens there)",
               errno.EADDRNOTAVAIL: f"this machine has no address {address.host}",
               errno.EACCES: "permission denied (ports below 1024 need privileges)"}.get(exc.errno, str(exc))
        raise InputError(f"{what} {address.host}:{address.port}: cannot listen there: {why}") from None
    finally:
        s.close()


def _cookie_token(cookie_header: str) -> str | None:
    for part in cookie_header.split(";"):
        k, sep, v = part.strip().partition("=")
        if sep and k == TOKEN_COOKIE:
            return unquote(v)
    return None


def request_allowed(token: str | None, remote_ip: str | None, path: str, cookie_header: str | None,
                    trust_loopback: bool = True) -> tuple[bool, bool]:
    """Whether an HTTP or WebSocket request may go on, and whether its token came in the URL (so the reply sets
    the cookie).

    Parameters
    ----------
    token : str or None
        The view's token; None lets every request in (a loopback-only view).
    remote_ip : str or None
        The peer's address.
    path : str
        The request target (``/?token=...``).
    cookie_header : str or None
        The ``Cookie`` header.
    trust_loopback : bool
        A loopback peer needs no token (the default; False checks it too).
    """
    if token is None:
        return True, False
    if trust_loopback and remote_ip is not None and is_loopback_host(remote_ip):
        return True, False
    try:
        query = parse_qs(urlsplit(path).query)
    except ValueError:
        query = {}
    given = query.get("token", [None])[-1]
    if given is not None and token_matches(token, given):
        return True, True
    cookie = _cookie_token(cookie_header or "")
    return (cookie is not None and token_matches(token, cookie)), False
