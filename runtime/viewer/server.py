"""The page and its feed over HTTP (aiohttp): ``/`` the page, ``/state`` the latest state as
JSON, ``/events`` every new state as server-sent events (at most ``PUSH_RATE`` a second)."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

from aiohttp import web

from runtime.viewer.feed import StateFeed

PAGE = Path(__file__).with_name("page.html")
PUSH_RATE = 20.0  # events per second per page, at most
HEARTBEAT_S = 10.0  # an idle stream sends a comment this often, so proxies keep it open


def make_app(feed: StateFeed) -> web.Application:
    """The aiohttp application serving ``feed``."""
    app = web.Application()
    page = PAGE.read_text()

    async def index(_request: web.Request) -> web.Response:
        return web.Response(text=page, content_type="text/html")

    async def state(_request: web.Request) -> web.Response:
        return web.json_response(feed.snapshot())

    async def events(request: web.Request) -> web.StreamResponse:
        response = web.StreamResponse(headers={"Content-Type": "text/event-stream",
                                               "Cache-Control": "no-cache"})
        await response.prepare(request)
        seen = -1
        try:
            while True:
                version = await feed.changed(seen, HEARTBEAT_S)
                if version == seen:
                    await response.write(b": still here\n\n")
                    continue
                seen = version
                await response.write(f"data: {json.dumps(feed.snapshot())}\n\n".encode())
                await asyncio.sleep(1.0 / PUSH_RATE)
        except ConnectionResetError:  # the page went away
            pass
        return response

    app.router.add_get("/", index)
    app.router.add_get("/state", state)
    app.router.add_get("/events", events)
    return app


async def start_server(feed: StateFeed, host: str, port: int) -> tuple[web.AppRunner, str]:
    """Serve ``feed`` on ``host:port`` (0: a free port); returns the runner and the page's URL."""
    runner = web.AppRunner(make_app(feed), handle_signals=False, access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, host, port)
    await site.start()
    bound = runner.addresses[0]
    shown = f"[{bound[0]}]" if ":" in bound[0] else bound[0]
    return runner, f"http://{shown}:{bound[1]}/"
