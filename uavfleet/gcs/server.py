"""The station's web server (aiohttp): the page, ``GET /api/state``, server-sent events, and the
one command, recall, behind three guards.

Viewing is open to whoever reaches the bound address (loopback by default). A command
(``POST /api/return``) must carry the command token printed at start (``X-GCS-Token``), the page's
CSRF token (``X-CSRF-Token``, only readable by a page of this origin), and an ``Origin`` header
naming this station; every request must name this station in ``Host`` (DNS rebinding). A request
that fails any check is refused before anything reaches the mesh.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import json
import secrets
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from importlib import resources
from typing import TYPE_CHECKING

from aiohttp import web

from uavfleet.fusion.recall import RecallError
from uavfleet.gcs.replay import Replay

if TYPE_CHECKING:
    from uavfleet.gcs.live import LiveFeed

#: How often the page gets a state when nothing changed (battery, link age, phases move too).
PUSH_PERIOD_S = 0.5
RECALL_TIMEOUT_S = 10.0
STATIC = resources.files("uavfleet.gcs") / "static"


@dataclass
class Station:
    """One running station's secrets and wiring."""

    source: LiveFeed | Replay
    """What the page shows: the mesh, live, or flight logs replayed."""
    host: str
    port: int
    tiles: str | None = None
    token: str = field(default_factory=lambda: secrets.token_urlsafe(24))
    csrf: str = field(default_factory=lambda: secrets.token_urlsafe(24))
    changed: asyncio.Event = field(default_factory=asyncio.Event)
    stopping: asyncio.Event = field(default_factory=asyncio.Event)

    @property
    def origin(self) -> str:
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"http://{host}:{self.port}"

    @property
    def url(self) -> str:
        """The page, with the command token in the fragment (never sent to a server)."""
        return f"{self.origin}/#token={self.token}"

    def allowed_hosts(self) -> set[str]:
        names = {self.origin.removeprefix("http://")}
        if self.host in ("127.0.0.1", "::1"):
            names.add(f"localhost:{self.port}")
        return names

    def allowed_origins(self) -> set[str]:
        return {f"http://{h}" for h in self.allowed_hosts()}


def _refuse(status: int, why: str) -> web.Response:
    return web.json_response({"error": why}, status=status)


def _same(a: str | None, b: str) -> bool:
    return a is not None and hmac.compare_digest(a.encode(), b.encode())


def command_refusal(station: Station, request: web.Request) -> str | None:
    """Why this command request must not run, or None."""
    if request.headers.get("Origin") not in station.allowed_origins():
        return "cross-origin request refused (Origin must be this station)"
    if not _same(request.headers.get("X-CSRF-Token"), station.csrf):
        return "missing or wrong CSRF token"
    if not _same(request.headers.get("X-GCS-Token"), station.token):
        return "missing or wrong command token (printed when the station started)"
    return None


#: The station a request is for (the app's own, so every handler is a plain function).
STATION = web.AppKey("station", Station)


def build_app(station: Station) -> web.Application:
    app = web.Application(middlewares=[_host_check], client_max_size=4096)
    app[STATION] = station
    app.router.add_get("/", _page)
    app.router.add_get("/static/{name}", _asset)
    app.router.add_get("/api/state", _state)
    app.router.add_get("/api/events", _events)
    app.router.add_post("/api/return", _recall)
    return app


@web.middleware
async def _host_check(
    request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
) -> web.StreamResponse:
    """Every request names this station in ``Host`` (DNS rebinding); every answer is hardened."""
    station = request.app[STATION]
    if request.host not in station.allowed_hosts():
        return _refuse(421, f"this station answers as {station.origin} only")
    response = await handler(request)
    response.headers["X-Content-Type-Options"] = "nosniff"
    response.headers["X-Frame-Options"] = "DENY"
    response.headers["Referrer-Policy"] = "no-referrer"
    return response


async def _page(request: web.Request) -> web.Response:
    station = request.app[STATION]
    html = (STATIC / "index.html").read_text(encoding="utf-8")
    settings = json.dumps({"csrf": station.csrf, "tiles": station.tiles})
    html = html.replace("{{SETTINGS}}", settings.replace("<", "\\u003c"))
    return web.Response(
        text=html,
        content_type="text/html",
        headers={
            "Cache-Control": "no-store",
            "Content-Security-Policy": "default-src 'self'; img-src 'self' data: *; "
            "style-src 'self'; script-src 'self'; frame-ancestors 'none'",
        },
    )


async def _asset(request: web.Request) -> web.Response:
    name = request.match_info["name"]
    kinds = {".js": "application/javascript", ".css": "text/css"}
    kind = next((k for s, k in kinds.items() if name.endswith(s)), None)
    entry = STATIC / name
    if kind is None or "/" in name or not entry.is_file():
        raise web.HTTPNotFound()
    return web.Response(text=entry.read_text(encoding="utf-8"), content_type=kind)


async def _state(request: web.Request) -> web.Response:
    source = request.app[STATION].source
    if "t" in request.query and isinstance(source, Replay):
        try:
            t = float(request.query["t"])
        except ValueError:
            return _refuse(400, "t must be a number of seconds")
        return web.json_response(source.state(t))
    return web.json_response(source.state())


async def _events(request: web.Request) -> web.StreamResponse:
    """Server-sent events: the state on every change, and every ``PUSH_PERIOD_S`` anyway."""
    station = request.app[STATION]
    response = web.StreamResponse(
        headers={"Content-Type": "text/event-stream", "Cache-Control": "no-store"}
    )
    await response.prepare(request)
    while not station.stopping.is_set():
        body = json.dumps(station.source.state(with_area=False))
        try:
            await response.write(f"data: {body}\n\n".encode())
        except (ConnectionResetError, RuntimeError):
            break
        station.changed.clear()
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(PUSH_PERIOD_S):
                await station.changed.wait()
    return response


async def _recall(request: web.Request) -> web.Response:
    """``POST /api/return`` ``{"vehicle": ID or null}``: behind the three guards, to the mesh."""
    station = request.app[STATION]
    refusal = command_refusal(station, request)
    if refusal is not None:
        return _refuse(403, refusal)
    source = station.source
    if isinstance(source, Replay):
        return _refuse(409, "a replay takes no commands")
    try:
        body = await request.json()
    except (json.JSONDecodeError, UnicodeDecodeError):
        return _refuse(400, 'the body must be JSON: {"vehicle": ID or null}')
    vehicle = body.get("vehicle") if isinstance(body, dict) else "bad"
    if vehicle is not None and (not isinstance(vehicle, int) or isinstance(vehicle, bool)):
        return _refuse(400, "vehicle must be an integer id or null (the whole fleet)")
    try:
        result = await source.recall(vehicle, RECALL_TIMEOUT_S)
    except RecallError as exc:
        return _refuse(404, str(exc))
    return web.json_response(
        {
            "vehicle": vehicle,
            "targets": sorted(result.targets),
            "acknowledged": sorted(result.acknowledged),
            "missing": result.missing,
        }
    )


async def serve(station: Station, stop: asyncio.Event, on_ready: Callable[[], None]) -> None:
    """Serve until ``stop`` is set."""
    app = build_app(station)
    runner = web.AppRunner(app, access_log=None, handle_signals=False, shutdown_timeout=1.0)
    await runner.setup()
    try:
        site = web.TCPSite(runner, station.host, station.port)
        await site.start()
        on_ready()
        await stop.wait()
    finally:
        station.stopping.set()
        station.changed.set()  # ends every event stream
        await runner.cleanup()
