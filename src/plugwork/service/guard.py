"""The service's edges, as pure ASGI middleware (HTTP and WebSocket alike): requests for
another host name refused (the usual defence against DNS rebinding), request bodies
bounded before they are read, and the headers that keep the page to its own assets."""

from __future__ import annotations

import base64
import hashlib
import re
from pathlib import Path
from typing import Iterable

#: host names every server answers to (its own machine)
LOOPBACK = ("127.0.0.1", "localhost", "::1")
#: the largest request body read (an SVG drawing or a design task, with room)
MAX_BODY = 4 * 1024 * 1024


def inline_script_hashes(page: Path) -> tuple[str, ...]:
    """CSP sources of the page's inline scripts (its import map): the page's own, by hash."""
    scripts = re.findall(r"<script(?![^>]*\bsrc=)[^>]*>(.*?)</script>", page.read_text(), flags=re.S)
    return tuple("'sha256-" + base64.b64encode(hashlib.sha256(s.encode()).digest()).decode() + "'" for s in scripts)


def _host_name(host_header: str) -> str:
    """A Host header's name, without port or IPv6 brackets."""
    if host_header.startswith("["):
        return host_header[1:host_header.find("]")]
    return host_header.rsplit(":", 1)[0] if host_header.count(":") == 1 else host_header


class Guard:
    """Refuses a request whose Host is not an allowed name (421; a WebSocket is closed before
    it opens), refuses a body larger than MAX_BODY before reading it (413), and adds the
    security headers to every answer."""

    def __init__(self, app, allowed_hosts: Iterable[str], script_hashes: tuple[str, ...] = ()) -> None:
        self.app = app
        self.allowed = {h.strip("[]").lower() for h in (*LOOPBACK, *allowed_hosts)}
        self.script_src = " ".join(("'self'", *script_hashes))

    async def __call__(self, scope, receive, send):
        if scope["type"] not in ("http", "websocket"):
            return await self.app(scope, receive, send)
        headers = {k.decode("latin-1").lower(): v.decode("latin-1") for k, v in scope.get("headers", ())}
        host = headers.get("host", "")
        if _host_name(host).lower() not in self.allowed:
            return await _refuse(scope, send, 421, f"this server does not answer for host {host!r} (see --allow-host)")
        if scope["type"] == "http":
            length = headers.get("content-length")
            if length is not None and (not length.isdigit() or int(length) > MAX_BODY):
                return await _refuse(scope, send, 413, f"request body over {MAX_BODY // (1024 * 1024)} MB")
            over = [False]
            await self.app(scope, _bounded(receive, over), self._with_headers(send, host, over))
            if over[0]:  # the app was told the client left; what it answered was not sent
                await _refuse(scope, send, 413, f"request body over {MAX_BODY // (1024 * 1024)} MB")
            return
        await self.app(scope, receive, send)

    def _with_headers(self, send, host: str, over: list):
        policy = (f"default-src 'self'; script-src {self.script_src}; style-src 'self'; img-src 'self' data: blob:; "
                  f"connect-src 'self' ws://{host} wss://{host}; object-src 'none'; base-uri 'none'; "
                  "frame-ancestors 'none'; form-action 'self'")
        extra = [(b"content-security-policy", policy.encode("latin-1")), (b"referrer-policy", b"no-referrer"),
                 (b"x-content-type-options", b"nosniff")]

        async def with_headers(message):
            if over[0]:
                return
            if message["type"] == "http.response.start":
                message = {**message, "headers": [*message.get("headers", ()), *extra]}
            await send(message)
        return with_headers


def _bounded(receive, over: list):
    """The body as it comes; once it passes MAX_BODY (a body sent without a length) the app
    is told the client left, and nothing more is read."""
    seen = 0

    async def bounded():
        nonlocal seen
        if over[0]:
            return {"type": "http.disconnect"}
        message = await receive()
        if message["type"] == "http.request":
            seen += len(message.get("body", b""))
            if seen > MAX_BODY:
                over[0] = True
                return {"type": "http.disconnect"}
        return message
    return bounded


async def _refuse(scope, send, status: int, why: str) -> None:
    if scope["type"] == "websocket":  # closed before it opens: the handshake is answered 403
        await send({"type": "websocket.close", "code": 1008, "reason": why[:120]})
        return
    body = ('{"detail": "' + why.replace('"', "'") + '"}').encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode()),
                            (b"connection", b"close")]})
    await send({"type": "http.response.body", "body": body})
