"""The live-navigation server: OpenIGTLink in, map positions out (HTTP, WebSocket, a page).

One asyncio loop holds everything, without threads:

* an OpenIGTLink TCP server on ``127.0.0.1:P`` (trackers and ``cardiac-unfold replay`` connect to
  it), and optionally a client of a tracker's own server (``--igtl-connect HOST:PORT``, as PLUS
  and 3D Slicer run it) that reconnects when the link drops;
* an HTTP server on ``127.0.0.1:H``: the page ``/``, ``GET /api/state`` (the published state),
  ``GET /api/map`` (the map's triangles, colours and labels), ``GET /api/pick?u=&v=`` (2D → 3D),
  ``POST /api/target`` (send a map point back to every OpenIGTLink peer as a POINT message),
  and the WebSocket ``/ws``: every mapped position is pushed to each client as it arrives, and a
  client may send positions as JSON (``{"device", "x", "y", "z"[, "t"]}`` or a list of them).

Each TCP read is decoded by :class:`~cardiac_unfold.live.igtl.StreamDecoder` and its positions are
mapped in one call of the unfold's :class:`~cardiac_unfold.live.mapper.LiveMapper`, then sent.
Malformed input of any kind (bad CRC, wrong sizes, NaN, oversized bodies, garbage, bad JSON) is
dropped and counted (``dropped``), never raised.
"""

from __future__ import annotations

import asyncio
import json
import math
import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cardiac_unfold.live import igtl
from cardiac_unfold.live.mapper import LiveMapper

__all__ = ["LiveServer", "ServerOptions"]

STATIC = Path(__file__).with_name("static")
#: largest WebSocket message accepted from a client (bytes)
WS_MAX_MSG = 1 << 20
#: bytes waiting unsent to one WebSocket client beyond which its updates are skipped
WS_BACKLOG = 1 << 20
#: reconnect delays of --igtl-connect (s): doubles up to the last
RECONNECT_S = (0.2, 0.4, 0.8, 1.6, 2.0)


@dataclass
class ServerOptions:
    host: str = "127.0.0.1"
    igtl_port: int = 18944
    http_port: int = 8080
    igtl_connect: tuple[str, int] | None = None
    devices: frozenset[str] | None = None
    max_body: int = igtl.DEFAULT_MAX_BODY
    log: object = field(default=sys.stderr)


class LiveServer:
    """Serve one unfold. ``await run(stop)`` until ``stop`` (an ``asyncio.Event``) is set."""

    def __init__(self, mapper: LiveMapper, opts: ServerOptions):
        self.mapper = mapper
        self.opts = opts
        self.devices: dict[str, dict] = {}
        self.dropped = 0
        self.ignored = 0
        self.unknown = 0
        self._unknown_seen: set[str] = set()
        self._ws: dict = {}  # WebSocket → its transport (to see a client that stopped reading)
        #: updates not sent to a WebSocket client that has more than WS_BACKLOG bytes unread
        self.ws_skipped = 0
        self._peers: set[asyncio.StreamWriter] = set()
        self._decoders: list[igtl.StreamDecoder] = []
        self._map_json = json.dumps(mapper.view.to_json()).encode()
        self.igtl_port = opts.igtl_port
        self.http_port = opts.http_port

    def _log(self, msg: str) -> None:
        print(msg, file=self.opts.log, flush=True)

    # ------------------------------------------------------------------------- positions
    def _accept(self, names: list[str]) -> np.ndarray:
        allowed = self.opts.devices
        keep = np.ones(len(names), bool)
        for i, n in enumerate(names):
            if allowed is not None and n not in allowed:
                keep[i] = False
                self.unknown += 1
                if n not in self._unknown_seen:
                    self._unknown_seen.add(n)
                    self._log(f"warning: position for unknown device {n!r} ignored (reported once)")
            elif n not in self.devices and n not in self._unknown_seen:
                self._unknown_seen.add(n)
                self._log(f"new device {n!r}")
        return keep

    async def ingest_and_push(self, positions: list[igtl.Position]) -> None:
        """:meth:`ingest`, then send the updates to every WebSocket client before returning
        (each send writes to the client's socket at once; no task hop on the way)."""
        updates = self.ingest(positions)
        if updates and self._ws:
            text = json.dumps(
                {"type": "positions", "positions": updates, "dropped": self.total_dropped}
            )
            for ws in list(self._ws):
                await self._send(ws, text)

    def ingest(self, positions: list[igtl.Position]) -> list[dict]:
        """Map positions, update the state, return the updates."""
        if not positions:
            return []
        names = [p.device for p in positions]
        keep = self._accept(names)
        if not keep.all():
            positions = [p for p, k in zip(positions, keep) if k]
            if not positions:
                return []
        P = np.array([p.xyz for p in positions], dtype=np.float64)
        res = self.mapper.map(P)
        now = time.time()
        cols = {k: v.tolist() for k, v in res.items()}
        updates = []
        for i, p in enumerate(positions):
            d = self.devices.get(p.device)
            received = (d["received"] if d else 0) + 1
            rec = {
                "x": float(P[i, 0]),
                "y": float(P[i, 1]),
                "z": float(P[i, 2]),
                "u": cols["u"][i],
                "v": cols["v"][i],
                "distance_mm": cols["distance_mm"][i],
                "face": cols["face"][i],
                "t": p.t if p.t > 0 else now,
                "received": received,
                "in_contact": cols["in_contact"][i],
            }
            if "segment" in cols:
                rec["segment"] = cols["segment"][i]
            self.devices[p.device] = rec
            updates.append({"device": p.device, **rec})
        return updates

    @property
    def total_dropped(self) -> int:
        return self.dropped + sum(d.dropped for d in self._decoders)

    def state(self) -> dict:
        return {
            "devices": self.devices,
            "dropped": self.total_dropped,
            "ignored": self.ignored + sum(d.ignored for d in self._decoders),
            "unknown": self.unknown,
            "ws_skipped": self.ws_skipped,
            "kind": self.mapper.kind,
        }

    async def _send(self, ws, text: str) -> None:
        if ws.closed:
            self._ws.pop(ws, None)
            return
        tr = self._ws.get(ws)
        if tr is not None and tr.get_write_buffer_size() > WS_BACKLOG:
            # a client that stopped reading (a frozen tab) must not stall everyone's positions:
            # it misses updates until it catches up (the next ones carry the latest state)
            self.ws_skipped += 1
            return
        try:
            await ws.send_str(text)
        except (ConnectionError, RuntimeError):
            self._ws.pop(ws, None)

    # ------------------------------------------------------------------------- OpenIGTLink
    async def _pump(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        dec = igtl.StreamDecoder(max_body=self.opts.max_body)
        self._decoders.append(dec)
        self._peers.add(writer)
        try:
            while True:
                data = await reader.read(1 << 16)
                if not data:
                    break
                await self.ingest_and_push(dec.feed(data))
        except (ConnectionError, asyncio.IncompleteReadError):
            pass
        finally:
            self._peers.discard(writer)
            writer.close()

    async def _client(self, reader, writer) -> None:
        peer = writer.get_extra_info("peername")
        self._log(f"igtl client connected {peer}")
        await self._pump(reader, writer)
        self._log(f"igtl client disconnected {peer}")

    async def _upstream(self, host: str, port: int) -> None:
        """--igtl-connect: a client of the tracker's server, reconnecting when it drops."""
        attempt = 0
        while True:
            try:
                reader, writer = await asyncio.open_connection(host, port)
            except OSError as exc:
                delay = RECONNECT_S[min(attempt, len(RECONNECT_S) - 1)]
                if attempt == 0:
                    self._log(f"igtl connect {host}:{port} failed ({exc.strerror or exc}); retrying")
                attempt += 1
                await asyncio.sleep(delay)
                continue
            attempt = 0
            self._log(f"igtl connected to {host}:{port}")
            await self._pump(reader, writer)
            self._log(f"igtl link to {host}:{port} dropped; reconnecting")
            await asyncio.sleep(RECONNECT_S[0])

    def send_target(self, xyz, name: str = "target") -> int:
        """Send a POINT message to every OpenIGTLink peer; returns how many got it."""
        msg = igtl.encode_point(name, xyz, name=name, t=time.time())
        n = 0
        for w in list(self._peers):
            if not w.is_closing():
                w.write(msg)
                n += 1
        return n

    @staticmethod
    async def _close_ws(ws, transport) -> None:
        """Close a WebSocket, waiting at most 0.5 s for a client that has stopped reading."""
        try:
            await asyncio.wait_for(ws.close(), 0.5)
        except (TimeoutError, ConnectionError, RuntimeError):
            if transport is not None:
                transport.abort()

    # ------------------------------------------------------------------------- HTTP
    def _app(self):
        from aiohttp import WSMsgType, web

        async def index(request):
            return web.FileResponse(STATIC / "index.html")

        async def state(request):
            return web.json_response(self.state())

        async def map_(request):
            return web.Response(body=self._map_json, content_type="application/json")

        def _uv(q):
            try:
                u, v = float(q["u"]), float(q["v"])
            except (KeyError, TypeError, ValueError):
                raise web.HTTPBadRequest(text="expected numbers u and v") from None
            if not (math.isfinite(u) and math.isfinite(v)):
                raise web.HTTPBadRequest(text="u and v must be finite")
            return u, v

        async def pick(request):
            return web.json_response(self.mapper.pick(*_uv(request.query)))

        async def target(request):
            try:
                body = await request.json()
            except (ValueError, UnicodeDecodeError):
                raise web.HTTPBadRequest(text="expected a JSON body {u, v}") from None
            if not isinstance(body, dict):
                raise web.HTTPBadRequest(text="expected a JSON object {u, v}")
            p = self.mapper.pick(*_uv(body))
            if p["face"] < 0:
                raise web.HTTPBadRequest(text="the point is outside the map")
            name = str(body.get("name") or "target")[:20]
            p["sent"] = self.send_target((p["x"], p["y"], p["z"]), name)
            return web.json_response(p)

        async def ws_handler(request):
            # no permessage-deflate: zlib per message costs latency, positions are ~300 bytes
            ws = web.WebSocketResponse(max_msg_size=WS_MAX_MSG, heartbeat=None, compress=False)
            await ws.prepare(request)
            tr = request.transport
            if tr is not None:
                # sends block (drain) only above the high-water mark: keep it far above the
                # backlog at which a slow client's updates are skipped, so nothing ever blocks
                tr.set_write_buffer_limits(high=8 * WS_BACKLOG)
            self._ws[ws] = tr
            await ws.send_str(json.dumps({"type": "state", **self.state()}))
            try:
                async for msg in ws:
                    if msg.type == WSMsgType.TEXT:
                        await self.ingest_and_push(self._json_positions(msg.data))
                    elif msg.type == WSMsgType.BINARY:
                        self.dropped += 1
                    elif msg.type == WSMsgType.ERROR:
                        break
            finally:
                self._ws.pop(ws, None)
            return ws

        app = web.Application(client_max_size=WS_MAX_MSG)
        app.add_routes([
            web.get("/", index),
            web.get("/api/state", state),
            web.get("/api/map", map_),
            web.get("/api/pick", pick),
            web.post("/api/target", target),
            web.get("/ws", ws_handler),
            web.static("/static", STATIC),
        ])  # fmt: skip
        return app

    def _json_positions(self, text: str) -> list[igtl.Position]:
        """JSON from a WebSocket client → positions; anything malformed is dropped and counted."""
        try:
            obj = json.loads(text)
        except ValueError:
            self.dropped += 1
            return []
        items = obj.get("positions", obj) if isinstance(obj, dict) else obj
        if isinstance(items, dict):
            items = [items]
        if not isinstance(items, list):
            self.dropped += 1
            return []
        out = []
        for it in items:
            try:
                dev = it["device"]
                xyz = (float(it["x"]), float(it["y"]), float(it["z"]))
                t = float(it.get("t", 0.0) or 0.0)
                if not isinstance(dev, str) or not dev or not all(map(math.isfinite, xyz)):
                    raise ValueError
            except (KeyError, TypeError, ValueError, AttributeError):
                self.dropped += 1
                continue
            out.append(igtl.Position(dev[:64], xyz, t, "JSON"))
        return out

    # ------------------------------------------------------------------------- run
    async def run(self, stop: asyncio.Event, *, ready=None) -> None:
        from aiohttp import web

        host = self.opts.host
        igtl_server = await asyncio.start_server(self._client, host, self.opts.igtl_port)
        self.igtl_port = igtl_server.sockets[0].getsockname()[1]
        runner = web.AppRunner(self._app(), access_log=None, handle_signals=False)
        await runner.setup()
        site = web.TCPSite(runner, host, self.opts.http_port)
        await site.start()
        self.http_port = site._server.sockets[0].getsockname()[1]
        up = None
        if self.opts.igtl_connect is not None:
            up = asyncio.ensure_future(self._upstream(*self.opts.igtl_connect))
        print(f"serving http://{host}:{self.http_port} igtl {host}:{self.igtl_port}", flush=True)
        if ready is not None:
            ready()
        try:
            await stop.wait()
        finally:
            if up is not None:
                up.cancel()
            igtl_server.close()
            for w in list(self._peers):
                w.close()
            await asyncio.gather(*(self._close_ws(ws, tr) for ws, tr in list(self._ws.items())))
            await igtl_server.wait_closed()
            await runner.shutdown()
            await runner.cleanup()
            self._log(f"stopped (dropped {self.total_dropped})")


def serve_forever(mapper: LiveMapper, opts: ServerOptions) -> None:
    """Run until SIGINT or SIGTERM, then shut down cleanly."""

    import gc

    # the objects made while loading (VTK, pyvista, the mesh, aiohttp) never die: moved out of
    # the collector's reach, a full collection no longer walks them (tens of ms, once in a while,
    # on some position's latency)
    gc.collect()
    gc.freeze()

    async def main():
        stop = asyncio.Event()
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, stop.set)
        await LiveServer(mapper, opts).run(stop)

    asyncio.run(main())
