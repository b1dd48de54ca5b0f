"""A bounded smoke run of the live server for ``make demo``: start ``serve`` on free loopback
ports, replay a few positions over OpenIGTLink, read ``/api/state``, stop. Never leaves a process
running: the server gets SIGTERM, and SIGKILL after ``timeout_s``."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np

from cardiac_unfold.live.replay import Trace, replay

READY = re.compile(r"serving http://127\.0\.0\.1:(\d+) igtl 127\.0\.0\.1:(\d+)")


def smoke(unfold: Path, xyz: np.ndarray, *, timeout_s: float = 60.0) -> dict:
    """Serve ``unfold``, send ``xyz`` (k, 3) mm as device ``demo`` at 50/s, return the state."""
    proc = subprocess.Popen([sys.executable, "-m", "cardiac_unfold", "serve", str(unfold),
                             "--igtl-port", "0", "--http-port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)  # fmt: skip
    try:
        line: list[str] = []
        t = threading.Thread(target=lambda: line.append(proc.stdout.readline()), daemon=True)
        t.start()
        t.join(timeout_s)
        m = READY.search(line[0]) if line else None
        if m is None:
            raise RuntimeError(f"serve printed no ready line within {timeout_s} s")
        http, port = int(m.group(1)), int(m.group(2))
        k = len(xyz)
        replay(Trace(("demo",) * k, np.asarray(xyz, float), np.arange(k) / 50.0), "127.0.0.1", port)
        end = time.monotonic() + 10
        while True:
            with urllib.request.urlopen(f"http://127.0.0.1:{http}/api/state", timeout=5) as r:
                state = json.loads(r.read())
            if state["devices"].get("demo", {}).get("received") == k or time.monotonic() > end:
                return state
            time.sleep(0.05)
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=10)
        proc.stdout.close()
