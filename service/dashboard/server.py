"""The dashboard's web server (aiohttp): the page, its two static files, and the fleet as
server-sent events. Read-only: every route is a GET, nothing a request sends reaches the
fleet or the vehicles.

`/events` sends a `snapshot` (every row and each vehicle's kept 30 minutes, so a page
opened late starts from the history) and then, every second, an `update` (every row, and
per vehicle only the points it has not sent yet). `/api/fleet` is the same snapshot as
one JSON document.
"""

from __future__ import annotations

import asyncio
import time
from importlib.resources import files
from typing import Any

import orjson
from aiohttp import web

from . import views
from .fleet import Fleet

STATIC = {
    "dashboard.js": "text/javascript",
    "dashboard.css": "text/css",
}
SECURITY_HEADERS = {
    # no inline script or style, nothing from elsewhere: what a vehicle sends is only data
    "Content-Security-Policy": "default-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
    "X-Content-Type-Options": "nosniff",
    "Referrer-Policy": "no-referrer",
    "Cache-Control": "no-store",
}


def _static(name: str) -> bytes:
    return files("packtherm.service.dashboard").joinpath("static", name).read_bytes()


class DashboardApp:
    """The aiohttp application over a `Fleet`."""

    def __init__(self, fleet: Fleet, stale_after_s: float, push_every_s: float = 1.0) -> None:
        self.fleet = fleet
        self.stale_after_s = stale_after_s
        self.push_every_s = push_every_s
        self.pages = {name: _static(name) for name in (*STATIC, "index.html")}

    def app(self) -> web.Application:
        app = web.Application()
        app.on_response_prepare.append(_headers)
        app.router.add_get("/", self.index)
        app.router.add_get("/static/{name}", self.static)
        app.router.add_get("/api/fleet", self.api_fleet)
        app.router.add_get("/events", self.events)
        return app

    async def index(self, _request: web.Request) -> web.Response:
        return web.Response(body=self.pages["index.html"], content_type="text/html",
                            charset="utf-8")  # fmt: skip

    async def static(self, request: web.Request) -> web.Response:
        name = request.match_info["name"]
        if name not in STATIC:
            raise web.HTTPNotFound()
        return web.Response(body=self.pages[name], content_type=STATIC[name], charset="utf-8")

    def _snapshot(self) -> tuple[dict[str, Any], dict[str, int]]:
        def read(vehicles, rejected):
            charts = [views.chart(v) for v in vehicles.values()]
            table = views.table(vehicles, rejected, time.time(), self.stale_after_s)
            return {"table": table, "charts": charts}, {c["vehicle"]: c["seq"] for c in charts}

        return self.fleet.read(read)

    def _update(self, sent: dict[str, int]) -> dict[str, Any]:
        def read(vehicles, rejected):
            charts = [views.chart(v, sent.get(vid, 0)) for vid, v in vehicles.items()
                      if v.seq != sent.get(vid)]  # fmt: skip
            table = views.table(vehicles, rejected, time.time(), self.stale_after_s)
            return {"table": table, "charts": charts}

        update = self.fleet.read(read)
        sent.update({c["vehicle"]: c["seq"] for c in update["charts"]})
        return update

    async def api_fleet(self, _request: web.Request) -> web.Response:
        snapshot, _ = self._snapshot()
        return web.Response(body=orjson.dumps(snapshot), content_type="application/json")

    async def events(self, request: web.Request) -> web.StreamResponse:
        resp = web.StreamResponse(headers={"Content-Type": "text/event-stream"})
        await resp.prepare(request)
        snapshot, sent = self._snapshot()
        await resp.write(_event("snapshot", snapshot))
        try:
            while True:
                await asyncio.sleep(self.push_every_s)
                await resp.write(_event("update", self._update(sent)))
        except ConnectionResetError:
            pass  # the page went away
        return resp


def _event(name: str, data: dict[str, Any]) -> bytes:
    """One server-sent event (orjson writes no raw newline, so data is one line)."""
    return b"event: " + name.encode() + b"\ndata: " + orjson.dumps(data) + b"\n\n"


async def _headers(_request: web.Request, resp: web.StreamResponse) -> None:
    resp.headers.update(SECURITY_HEADERS)
