"""The server over real sockets on 127.0.0.1: OpenIGTLink in, /api/state and /ws out."""

from __future__ import annotations

import asyncio
import json
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

from cardiac_unfold.live import igtl
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import read_mesh

PUBLISHED = {"x", "y", "z", "u", "v", "distance_mm", "face", "t", "received"}


def _send(port, *msgs):
    with socket.create_connection(("127.0.0.1", port), timeout=5) as s:
        for m in msgs:
            s.sendall(m)


def test_state_is_the_published_shape_and_exact(serve, la_unfold):
    um = UnfoldMap.from_mesh(read_mesh(la_unfold))
    P = um.V[[10, 500, 1500]] + [[0.5, -0.25, 1.0]]
    want = um.to_uv(P)
    with serve(la_unfold) as srv:
        assert srv.state() == {"devices": {}, "dropped": 0, "ignored": 0, "unknown": 0,
                               "ws_skipped": 0, "kind": "la"}  # fmt: skip
        _send(srv.igtl_port, igtl.encode_transform("cath1", P[0], t=100.25),
              igtl.encode_position("cath2", P[1]), igtl.encode_point("lead", P[2]),
              igtl.encode_transform("cath1", P[0]))  # fmt: skip
        s = srv.wait_for(lambda s: len(s["devices"]) == 3 and s["devices"]["cath1"]["received"] == 2)
    assert set(s) >= {"devices", "dropped"} and s["dropped"] == 0
    for k, name in enumerate(["cath1", "cath2", "lead"]):
        d = s["devices"][name]
        assert set(d) >= PUBLISHED
        # float32 on the wire: positions within 1e-5 mm of the sent ones, the map alike
        np.testing.assert_allclose([d["x"], d["y"], d["z"]], P[k], atol=1e-4)
        np.testing.assert_allclose([d["u"], d["v"]], want.uv[k], atol=1e-3)
        np.testing.assert_allclose(d["distance_mm"], want.distance_mm[k], atol=1e-3)
        assert d["face"] == want.face[k]
    assert s["devices"]["cath2"]["received"] == 1
    assert abs(s["devices"]["cath2"]["t"] - time.time()) < 60  # no sender time: arrival time


def test_websocket_in_and_out(serve, la_unfold):
    import aiohttp

    um = UnfoldMap.from_mesh(read_mesh(la_unfold))
    p = um.V[42] + 0.1

    async def go(srv):
        async with aiohttp.ClientSession() as s, s.ws_connect(srv.url + "/ws") as ws:
            first = json.loads((await ws.receive(timeout=5)).data)
            assert first["type"] == "state"
            await ws.send_str(json.dumps({"device": "json1", "x": p[0], "y": p[1], "z": p[2]}))
            await ws.send_str("{not json")
            await ws.send_str(json.dumps([{"device": "j", "x": "a", "y": 0, "z": 0}]))
            await ws.send_bytes(b"\0\1")
            msg = json.loads((await ws.receive(timeout=5)).data)
            assert msg["type"] == "positions"
            (pos,) = msg["positions"]
            assert pos["device"] == "json1"
            np.testing.assert_allclose([pos["u"], pos["v"]], um.to_uv([p]).uv[0], atol=1e-9)
            # an OpenIGTLink position arrives on the WebSocket too
            await asyncio.to_thread(_send, srv.igtl_port, igtl.encode_transform("ig", p))
            msg = json.loads((await ws.receive(timeout=5)).data)
            assert msg["positions"][0]["device"] == "ig"

    with serve(la_unfold) as srv:
        asyncio.run(go(srv))
        s = srv.wait_for(lambda s: s["dropped"] == 3)
        assert set(s["devices"]) == {"json1", "ig"}


def test_unknown_device_reported_once(serve, la_unfold):
    with serve(la_unfold, "--devices", "cath1") as srv:
        _send(srv.igtl_port, *[igtl.encode_transform("intruder", (0, 0, 0))] * 5,
              igtl.encode_transform("cath1", (1, 2, 3)))  # fmt: skip
        s = srv.wait_for(lambda s: "cath1" in s["devices"])
        assert s["unknown"] == 5 and set(s["devices"]) == {"cath1"}
        srv.stop()
        assert srv.stderr().count("unknown device 'intruder'") == 1


def test_pick_and_target_back_over_openigtlink(serve, la_unfold):
    um = UnfoldMap.from_mesh(read_mesh(la_unfold))
    uv = um.uv[um.F[7]].mean(axis=0)
    with serve(la_unfold) as srv:
        with urllib.request.urlopen(f"{srv.url}/api/pick?u={uv[0]}&v={uv[1]}", timeout=5) as r:
            p = json.loads(r.read())
        np.testing.assert_allclose([p["x"], p["y"], p["z"]], um.V[um.F[7]].mean(axis=0), atol=1e-9)
        with socket.create_connection(("127.0.0.1", srv.igtl_port), timeout=5) as s:
            srv.wait_for(lambda st: True)  # the server has accepted the peer by now
            time.sleep(0.2)
            req = urllib.request.Request(f"{srv.url}/api/target", method="POST",
                                         data=json.dumps({"u": uv[0], "v": uv[1]}).encode())
            with urllib.request.urlopen(req, timeout=5) as r:
                assert json.loads(r.read())["sent"] == 1
            buf = b""
            while len(buf) < 58 + 136:
                buf += s.recv(4096)
        (pt,) = igtl.StreamDecoder().feed(buf)
        assert pt.kind == "POINT" and pt.device == "target"
        np.testing.assert_allclose(pt.xyz, um.V[um.F[7]].mean(axis=0), atol=1e-4)  # float32
        for bad in ("u=a&v=1", "u=1", "u=nan&v=0"):
            with pytest.raises(urllib.error.HTTPError, match="400"):
                urllib.request.urlopen(f"{srv.url}/api/pick?{bad}", timeout=5)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_clean_shutdown(serve, la_unfold, sig):
    with serve(la_unfold) as srv:
        c = socket.create_connection(("127.0.0.1", srv.igtl_port), timeout=5)
        c.sendall(igtl.encode_transform("a", (0, 0, 0)))
        srv.wait_for(lambda s: "a" in s["devices"])
        t0 = time.monotonic()
        assert srv.stop(sig) == 0
        assert time.monotonic() - t0 < 5
        assert "stopped" in srv.stderr()
        assert c.recv(10) == b""  # the peer's connection was closed, not left hanging
        c.close()


def test_client_mode_reconnects(serve, la_unfold):
    """--igtl-connect: the server is the client of a tracker's server, and reconnects."""
    lsock = socket.socket()
    lsock.bind(("127.0.0.1", 0))
    lsock.listen(1)
    lsock.settimeout(20)
    port = lsock.getsockname()[1]
    with serve(la_unfold, "--igtl-connect", f"127.0.0.1:{port}") as srv:
        for k in range(3):  # three connections: the first and two reconnects
            conn, _ = lsock.accept()
            conn.sendall(igtl.encode_transform("tracked", (k, 0, 0)))
            srv.wait_for(lambda s, k=k: s["devices"].get("tracked", {}).get("received") == k + 1)
            conn.close()
    lsock.close()


def test_no_server_yet_then_up(serve, la_unfold):
    """The tracker's server starts after us: the client keeps retrying until it is there."""
    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    port = probe.getsockname()[1]
    probe.close()
    with serve(la_unfold, "--igtl-connect", f"127.0.0.1:{port}") as srv:
        time.sleep(1.0)
        lsock = socket.create_server(("127.0.0.1", port))
        lsock.settimeout(20)
        conn, _ = lsock.accept()
        conn.sendall(igtl.encode_transform("late", (1, 1, 1)))
        srv.wait_for(lambda s: "late" in s["devices"])
        conn.close()
        lsock.close()


def test_replay_cli_sends_at_recorded_rate(serve, la_unfold, tmp_path):
    tr = tmp_path / "trace.csv"
    rows = ["id,t,x,y,z"] + [f"c{i % 2},{0.05 * i:.2f},{i},0,10" for i in range(20)]
    tr.write_text("\n".join(rows) + "\n")
    with serve(la_unfold) as srv:
        t0 = time.monotonic()
        r = subprocess.run([sys.executable, "-m", "cardiac_unfold", "replay", str(tr), "--to",
                            f"127.0.0.1:{srv.igtl_port}"], capture_output=True, text=True,
                           timeout=30)  # fmt: skip
        took = time.monotonic() - t0
        assert r.returncode == 0, r.stderr
        s = srv.wait_for(lambda s: s["devices"].get("c1", {}).get("received") == 10)
    assert s["devices"]["c0"]["received"] == 10 and s["devices"]["c1"]["x"] == 19
    # 19 intervals of 50 ms: at least 0.95 s; the start of Python is the rest
    assert took >= 0.95
    assert s["devices"]["c1"]["t"] - s["devices"]["c0"]["t"] == pytest.approx(0.05, abs=1e-3)


@pytest.mark.parametrize("argv,match", [
    (["serve", "missing.vtp"], "error:"),
    (["serve", "{unfold}", "--igtl-connect", "nohost"], "error: --igtl-connect 'nohost'"),
    (["serve", "{unfold}", "--igtl-port", "70000"], "error: argument --igtl-port"),
    (["serve", "{unfold}", "--devices", ","], "error: --devices is empty"),
    (["serve", "{unfold}", "--scalar", "nope"], "error: --scalar 'nope'"),
    (["replay", "{trace}", "--to", "127.0.0.1:x"], "error: --to"),
    (["replay", "{bad}", "--to", "127.0.0.1:9"], "error: .*line 2"),
    (["replay", "{trace}", "--to", "127.0.0.1:{closed}"], "error: cannot connect"),
])  # fmt: skip
def test_bad_input_one_error_line(argv, match, la_unfold, tmp_path):
    import re

    (tmp_path / "t.csv").write_text("x,y,z\n1,2,3\n")
    (tmp_path / "b.csv").write_text("x,y,z\n1,a,3\n")
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    closed = s.getsockname()[1]
    s.close()
    argv = [a.format(unfold=la_unfold, trace=tmp_path / "t.csv", bad=tmp_path / "b.csv",
                     closed=closed) for a in argv]  # fmt: skip
    r = subprocess.run([sys.executable, "-m", "cardiac_unfold", *argv], capture_output=True,
                       text=True, timeout=60, cwd=tmp_path)  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and re.match(match, lines[0]), r.stderr


def test_busy_port_is_an_error(la_unfold):
    s = socket.create_server(("127.0.0.1", 0))
    try:
        port = s.getsockname()[1]
        r = subprocess.run([sys.executable, "-m", "cardiac_unfold", "serve", str(la_unfold),
                            "--igtl-port", str(port), "--http-port", "0"],
                           capture_output=True, text=True, timeout=60)  # fmt: skip
    finally:
        s.close()
    assert r.returncode == 2 and r.stderr.startswith("error: cannot listen"), r.stderr





def test_bullseye_state_has_the_segment(serve, lv_unfold):
    mesh = read_mesh(lv_unfold)
    seg = np.asarray(mesh.point_data["aha_segment"])
    # a vertex all of whose triangles lie in one segment: its position gets that segment
    same = (seg[mesh.F] == seg[mesh.F][:, :1]).all(axis=1)
    inner = np.setdiff1d(np.arange(mesh.n_vertices), np.unique(mesh.F[~same]))
    i = int(inner[len(inner) // 2])
    with serve(lv_unfold) as srv:
        _send(srv.igtl_port, igtl.encode_position("lead", mesh.V[i]))
        d = srv.wait_for(lambda s: "lead" in s["devices"])["devices"]["lead"]
        assert srv.state()["kind"] == "lv"
    assert d["segment"] == seg[i] and d["distance_mm"] < 1e-4  # float32 of a vertex
    np.testing.assert_allclose([d["u"], d["v"]], mesh.point_data["bullseye"][i], atol=1e-5)


def test_a_stalled_websocket_client_does_not_stall_the_others(serve, la_unfold):
    """A client that never reads (a frozen tab): the others still get every position."""
    import aiohttp

    n = 30_000  # ~9 MB of updates: far beyond the stalled socket's buffers + WS_BACKLOG (1 MB)

    async def go(srv):
        stalled = socket.socket()
        stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
        stalled.connect(("127.0.0.1", srv.http_port))
        stalled.sendall(b"GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\n"
                        b"Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                        b"Sec-WebSocket-Version: 13\r\n\r\n")  # fmt: skip
        got = 0
        async with aiohttp.ClientSession() as s, s.ws_connect(srv.url + "/ws") as ws:
            await ws.receive(timeout=5)
            stream = b"".join(igtl.encode_transform("fast", (k, 0, 0)) for k in range(n))
            await asyncio.to_thread(_send, srv.igtl_port, stream)
            end = time.monotonic() + 60
            while got < n and time.monotonic() < end:
                msg = await ws.receive(timeout=30)
                got += len(json.loads(msg.data)["positions"])
        stalled.close()
        return got

    with serve(la_unfold) as srv:
        assert asyncio.run(go(srv)) == n
        s = srv.state()
        assert s["devices"]["fast"]["received"] == n and s["ws_skipped"] > 0
