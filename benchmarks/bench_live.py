"""Live server: OpenIGTLink send → WebSocket receive latency, and sustained throughput.

    .venv/bin/python benchmarks/bench_live.py [--unfold UNFOLD.vtp] [--latency-n 1000]
        [--sustained-n 20000] [--sustained-rate 2000]

Starts ``cardiac-unfold serve`` in a subprocess on 127.0.0.1 (ports picked by the OS), connects a
WebSocket client to ``/ws`` and an OpenIGTLink sender to the igtl port, both in this process on one
clock (``time.perf_counter``), and measures

1. in-process mapping of one position (``LiveMapper.map``: the unfold's locator), wall and CPU;
2. latency, send of a TRANSFORM → its position received on the WebSocket, at 100 positions/s;
3. sustained: ``--sustained-n`` positions paced at ``--sustained-rate`` per second (10 ms bursts),
   then the same number as fast as the socket takes them; every one must arrive on the WebSocket
   and be counted in ``/api/state`` (loss = sent − received).

Without ``--unfold`` the LA phantom is unfolded first (standard layout). All traffic goes to
127.0.0.1; every loop is bounded in count and time. Results go in benchmarks/README.md ("Live").
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from cardiac_unfold.live import igtl

READY = re.compile(r"serving http://127\.0\.0\.1:(\d+) igtl 127\.0\.0\.1:(\d+)")


def make_unfold(d: Path) -> Path:
    from cardiac_unfold.cli import main

    main(["phantom", "la_open", "-o", str(d / "la.vtp")])
    main(["la", str(d / "la.vtp"), "-o", str(d / "unfold.vtp"), "--layout", "standard"])
    return d / "unfold.vtp"


def in_process(unfold: Path, n: int = 5000) -> dict:
    from cardiac_unfold.live.mapper import LiveMapper
    from cardiac_unfold.mesh import read_mesh

    mesh = read_mesh(unfold)
    lm = LiveMapper(mesh)
    rng = np.random.default_rng(0)
    P = mesh.V[rng.integers(0, mesh.n_vertices, n)] + rng.normal(0, 3.0, (n, 3))
    wall, cpu = np.empty(n), np.empty(n)
    for k in range(n):
        t0, c0 = time.perf_counter(), time.thread_time()
        lm.map(P[k])
        wall[k], cpu[k] = time.perf_counter() - t0, time.thread_time() - c0
    q = lambda a: [round(float(x) * 1e3, 3) for x in np.percentile(a, [50, 99])]  # noqa: E731
    return {"n": n, "wall_ms_p50_p99": q(wall), "cpu_ms_p50_p99": q(cpu),
            "backend": lm.umap.surface.backend, "n_faces": int(mesh.F.shape[0])}  # fmt: skip


async def network(http: int, port: int, args) -> dict:
    import aiohttp

    out = {}
    async with aiohttp.ClientSession() as session, session.ws_connect(
        f"http://127.0.0.1:{http}/ws", max_msg_size=0
    ) as ws:
        await ws.receive(timeout=10)  # the initial state
        reader, writer = await asyncio.open_connection("127.0.0.1", port)
        sock = writer.get_extra_info("socket")
        import socket

        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        got: dict[str, list] = {}

        async def receive(device: str, n: int, deadline: float):
            while len(got.setdefault(device, [])) < n and time.perf_counter() < deadline:
                try:
                    msg = await ws.receive(timeout=max(0.01, deadline - time.perf_counter()))
                except TimeoutError:
                    break
                if msg.type != aiohttp.WSMsgType.TEXT:
                    break
                now, wall = time.perf_counter(), time.time()
                for p in json.loads(msg.data)["positions"]:
                    got.setdefault(p["device"], []).append((int(p["x"]), now, wall, p["t"]))

        # 2. latency at 100/s
        n = args.latency_n
        sent = np.empty(n)
        sent_wall = np.empty(n)
        recv_task = asyncio.ensure_future(receive("lat", n, time.perf_counter() + n / 100 + 30))
        t0 = time.perf_counter()
        for k in range(n):
            due = t0 + k / 100.0
            await asyncio.sleep(max(0.0, due - time.perf_counter()))
            sent[k], sent_wall[k] = time.perf_counter(), time.time()
            writer.write(igtl.encode_transform("lat", (k, 0.0, 10.0)))
            await writer.drain()
        await recv_task
        lat = np.array([t - sent[k] for k, t, *_ in got["lat"]]) * 1e3
        # where the time goes: the server stamps t (wall clock, same machine) when it maps the
        # position; send → mapped, and mapped → received by the WebSocket client
        to_srv = np.array([ts - sent_wall[k] for k, _, _, ts in got["lat"]]) * 1e3
        to_ws = np.array([w - ts for _, _, w, ts in got["lat"]]) * 1e3
        pq = lambda a: [round(float(x), 3) for x in np.percentile(a, [50, 99])]  # noqa: E731
        out["latency"] = {"sent": n, "received": len(lat), "rate_hz": 100,
                          "ms_p50_p99_max": [round(float(x), 3) for x in
                                             (*np.percentile(lat, [50, 99]), lat.max())],
                          "send_to_mapped_ms_p50_p99": pq(to_srv),
                          "mapped_to_ws_ms_p50_p99": pq(to_ws)}  # fmt: skip

        # 3. sustained, paced then flat out
        for label, rate in (("paced", args.sustained_rate), ("flat_out", None)):
            dev = f"s_{label}"
            n = args.sustained_n
            msgs = [igtl.encode_transform(dev, (k, 0.0, 10.0)) for k in range(n)]
            recv_task = asyncio.ensure_future(receive(dev, n, time.perf_counter() + 120))
            t0 = time.perf_counter()
            burst = max(1, int(rate / 100)) if rate else 200
            for i in range(0, n, burst):
                if rate:
                    await asyncio.sleep(max(0.0, t0 + i / rate - time.perf_counter()))
                writer.write(b"".join(msgs[i : i + burst]))
                await writer.drain()
            t_sent = time.perf_counter() - t0
            await recv_task
            t_all = time.perf_counter() - t0
            seq = [k for k, *_ in got[dev]]
            out[label] = {"sent": n, "received_ws": len(seq), "in_order": seq == sorted(seq),
                          "lost": n - len(set(seq)), "send_rate_per_s": round(n / t_sent),
                          "end_to_end_rate_per_s": round(len(seq) / t_all)}  # fmt: skip
        writer.close()
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--unfold", type=Path)
    ap.add_argument("--latency-n", type=int, default=1000)
    ap.add_argument("--sustained-n", type=int, default=20000)
    ap.add_argument("--sustained-rate", type=float, default=2000.0)
    ap.add_argument("--json", type=Path)
    ap.add_argument("--nice", type=int, default=0,
                    help="run server and benchmark at this niceness (negative needs root): shows"
                    " how much of the tail is the scheduler")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as td:
        unfold = args.unfold or make_unfold(Path(td))
        res = {"machine": f"{platform.machine()} {platform.python_version()}",
               "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())}  # fmt: skip
        if args.nice:
            os.nice(args.nice)
            res["nice"] = args.nice
        res["in_process"] = in_process(unfold)
        proc = subprocess.Popen([sys.executable, "-m", "cardiac_unfold", "serve", str(unfold),
                                 "--igtl-port", "0", "--http-port", "0"],
                                stdout=subprocess.PIPE, text=True)  # fmt: skip
        try:
            m = READY.search(proc.stdout.readline())
            if m is None:
                raise SystemExit("server did not start")
            http, port = int(m.group(1)), int(m.group(2))
            res.update(asyncio.run(asyncio.wait_for(network(http, port, args), 600)))
            import urllib.request

            with urllib.request.urlopen(f"http://127.0.0.1:{http}/api/state", timeout=10) as r:
                st = json.loads(r.read())
            res["state_received"] = {k: v["received"] for k, v in st["devices"].items()}
            res["state_dropped"] = st["dropped"]
        finally:
            proc.terminate()
            proc.wait(timeout=20)
            proc.stdout.close()
    print(json.dumps(res, indent=2))
    if args.json:
        args.json.write_text(json.dumps(res, indent=2) + "\n")


if __name__ == "__main__":
    main()
