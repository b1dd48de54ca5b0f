"""Fixtures of the live-navigation tests: an LA and an LV unfold, and a server in a subprocess.

Every server binds 127.0.0.1 on ports the OS picks (0), prints them in its ready line, and is
stopped with SIGTERM (killed after a bounded wait) whatever the test did.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import pytest

pytest.importorskip("aiohttp", reason="extra 'live' (aiohttp) not installed")

READY = re.compile(r"serving http://127\.0\.0\.1:(\d+) igtl 127\.0\.0\.1:(\d+)")
START_TIMEOUT_S = 60.0  # numba compiles the BVH once per machine (~15 s), then caches it


@pytest.fixture(scope="session")
def la_unfold(tmp_path_factory) -> Path:
    from cardiac_unfold.cli import main

    d = tmp_path_factory.mktemp("live_la")
    assert main(["phantom", "la_open", "-o", str(d / "la.vtp")]) == 0
    assert main(["la", str(d / "la.vtp"), "-o", str(d / "unfold.vtp"), "--layout", "standard"]) == 0
    return d / "unfold.vtp"


@pytest.fixture(scope="session")
def lv_unfold(tmp_path_factory) -> Path:
    from cardiac_unfold.cli import main

    d = tmp_path_factory.mktemp("live_lv")
    assert main(["phantom", "lv", "-o", str(d / "lv.vtp")]) == 0
    assert main(["phantom", "rv", "-o", str(d / "rv.vtp")]) == 0
    rc = main(["lv", str(d / "lv.vtp"), "--rv", str(d / "rv.vtp"), "-o", str(d / "be.vtp"),
               "--segments", "17"])  # fmt: skip
    assert rc == 0
    return d / "be.vtp"


class Server:
    def __init__(self, proc, http_port, igtl_port, stderr_lines, reader=None):
        self._reader = reader
        self.proc = proc
        self.http_port = http_port
        self.igtl_port = igtl_port
        self._err = stderr_lines

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.http_port}"

    def stderr(self) -> str:
        return "".join(self._err)

    def state(self) -> dict:
        import json
        import urllib.request

        with urllib.request.urlopen(self.url + "/api/state", timeout=5) as r:
            return json.loads(r.read())

    def wait_for(self, pred, timeout_s: float = 10.0) -> dict:
        end = time.monotonic() + timeout_s
        while True:
            s = self.state()
            if pred(s):
                return s
            if time.monotonic() > end:
                raise AssertionError(f"state never satisfied the condition: {s}")
            time.sleep(0.02)

    def stop(self, sig=signal.SIGTERM, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout=timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=5)
                raise AssertionError(f"server did not stop within {timeout_s} s") from None
        self._reader_done()
        return self.proc.returncode

    def _reader_done(self):
        if self._reader is not None:
            self._reader.join(5)


@contextmanager
def run_server(unfold, *extra):
    cmd = [sys.executable, "-m", "cardiac_unfold", "serve", str(unfold),
           "--igtl-port", "0", "--http-port", "0", *extra]  # fmt: skip
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    err: list[str] = []
    reader = threading.Thread(target=lambda: err.extend(iter(proc.stderr.readline, "")),
                              daemon=True)
    reader.start()
    line: list[str] = []
    t = threading.Thread(target=lambda: line.append(proc.stdout.readline()), daemon=True)
    t.start()
    t.join(START_TIMEOUT_S)
    m = READY.search(line[0]) if line else None
    if m is None:
        proc.kill()
        proc.wait(timeout=5)
        _close(proc, reader)
        raise AssertionError(f"no ready line within {START_TIMEOUT_S} s: {line} {''.join(err)}")
    srv = Server(proc, int(m.group(1)), int(m.group(2)), err, reader)
    try:
        yield srv
    finally:
        try:
            srv.stop()
        finally:
            _close(proc, reader)


def _close(proc, reader):
    reader.join(5)
    proc.stdout.close()
    proc.stderr.close()


@pytest.fixture
def serve():
    return run_server
