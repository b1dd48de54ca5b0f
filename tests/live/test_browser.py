"""End to end: server + `cardiac-unfold replay` over real OpenIGTLink on 127.0.0.1 + Debian's
headless chromium driven by Playwright: the markers land at the right places of the drawn map.

Skipped (with the reason) where chromium or the playwright package is absent. Set
``CARDIAC_UNFOLD_SCREENSHOT=PATH`` to keep the screenshot (docs/img/live_la.png is made so).
"""

from __future__ import annotations

import os
import shutil
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from cardiac_unfold.live import igtl
from cardiac_unfold.mapping.locate import UnfoldMap
from cardiac_unfold.mesh import read_mesh, write_mesh

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _face_normals(V, F):
    n = np.cross(V[F[:, 1]] - V[F[:, 0]], V[F[:, 2]] - V[F[:, 0]])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


@pytest.fixture
def browser():
    if CHROMIUM is None:
        pytest.skip("chromium not installed (apt-get install chromium)")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright (extra 'test') absent")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"], timeout=30_000)
        try:
            yield b
        finally:
            b.close()


def _expected_px(rect, bounds, uv):
    """SVG 'xMidYMid meet' of the map's bounding box into the overlay's box (v up): computed
    here from the SVG rule, independently of the page's own code."""
    u0, v0, u1, v1 = bounds
    s = min(rect["width"] / (u1 - u0), rect["height"] / (v1 - v0))
    ox = rect["x"] + (rect["width"] - s * (u1 - u0)) / 2
    oy = rect["y"] + (rect["height"] - s * (v1 - v0)) / 2
    return np.c_[ox + s * (uv[:, 0] - u0), oy + s * (v1 - uv[:, 1])]


def test_markers_follow_a_replayed_trace(serve, la_unfold, browser, tmp_path):
    # a synthetic activation-time layer (ms) growing away from the map's lower-left corner, to
    # show the page's scalar layer
    mesh = read_mesh(la_unfold)
    uv0 = np.asarray(mesh.point_data["uv"])
    mesh = mesh.with_point_data(lat_ms=np.hypot(uv0[:, 0], uv0[:, 1]) * 2.0)
    la_unfold = write_mesh(mesh, tmp_path / "unfold_lat.vtp")
    um = UnfoldMap.from_mesh(mesh)
    # two catheters, each walking over 5 triangles 2 mm off the wall; the last stop of each is
    # where its marker must end up (centroid + 2 mm along the normal maps to the centroid's uv)
    rng = np.random.default_rng(7)
    faces = rng.choice(mesh.F.shape[0], 10, replace=False)
    P = mesh.V[mesh.F[faces]].mean(axis=1) + 2.0 * _face_normals(mesh.V, mesh.F)[faces]
    rows = ["id,t,x,y,z"]
    for k in range(10):
        rows.append(f"cath{k % 2 + 1},{0.1 * k:.1f},{float(P[k, 0])!r},{float(P[k, 1])!r},{float(P[k, 2])!r}")
    (tmp_path / "trace.csv").write_text("\n".join(rows) + "\n")
    final = {"cath1": um.to_uv(P[8:9]).uv[0], "cath2": um.to_uv(P[9:10]).uv[0]}
    np.testing.assert_allclose(final["cath1"], um.uv[mesh.F[faces[8]]].mean(axis=0), atol=1e-9)

    with serve(la_unfold) as srv:
        page = browser.new_page(viewport={"width": 1100, "height": 680})
        page.goto(srv.url + "/", timeout=30_000)
        page.wait_for_function("window.cu && window.cu.map !== null", timeout=30_000)
        r = subprocess.run([sys.executable, "-m", "cardiac_unfold", "replay",
                            str(tmp_path / "trace.csv"), "--to", f"127.0.0.1:{srv.igtl_port}"],
                           capture_output=True, text=True, timeout=60)  # fmt: skip
        assert r.returncode == 0, r.stderr
        page.wait_for_function("window.cu.updates >= 10", timeout=30_000)
        page.wait_for_timeout(200)  # one animation frame at least
        rect = page.eval_on_selector("#overlay", "e => e.getBoundingClientRect().toJSON()")
        bounds = page.evaluate("window.cu.map.bounds")
        for name, uv in final.items():
            box = page.eval_on_selector(f'.marker[data-device="{name}"]',
                                        "e => e.getBoundingClientRect().toJSON()")
            centre = np.array([box["x"] + box["width"] / 2, box["y"] + box["height"] / 2])
            want = _expected_px(rect, bounds, uv[None])[0]
            # float32 on the wire and sub-pixel layout: within one pixel
            assert np.linalg.norm(centre - want) < 1.0, (name, centre, want)
            # the trail holds every stop of this catheter
            n = page.eval_on_selector(f'.trail[data-device="{name}"]',
                                      "e => e.points.numberOfItems")
            assert n == 5
        # the readout shows each device's distance to the wall (2.0 mm) and its count
        txt = page.inner_text("#devices")
        assert txt.count("2.0") >= 2 and "cath1" in txt and "cath2" in txt
        # the map is drawn under the markers: the canvas pixel there is not the background
        pix = page.evaluate(
            """([x, y]) => Array.from(document.getElementById('map').getContext('2d')
                 .getImageData(x, y, 1, 1).data)""",
            [float(_expected_px({"x": 0, "y": 0, "width": 640, "height": 640}, bounds,
                                final["cath1"][None])[0, 0]),
             float(_expected_px({"x": 0, "y": 0, "width": 640, "height": 640}, bounds,
                                final["cath1"][None])[0, 1])])  # fmt: skip
        assert pix[3] == 255
        # click on the map → its 3D point, as the 2D→3D lookup gives it
        target_uv = um.uv[mesh.F[faces[0]]].mean(axis=0)
        px = _expected_px(rect, bounds, target_uv[None])[0]
        page.mouse.click(float(px[0]), float(px[1]))
        page.wait_for_function("window.cu.picked !== null", timeout=10_000)
        picked = page.evaluate("window.cu.picked")
        want_xyz = um.to_xyz([[picked["u"], picked["v"]]]).xyz[0]
        np.testing.assert_allclose([picked["x"], picked["y"], picked["z"]], want_xyz, atol=1e-9)
        # a click lands within a pixel of where it was aimed: the pick is near the centroid
        assert np.linalg.norm(np.array([picked["u"], picked["v"]]) - target_uv) < 0.5  # mm
        assert "lat_ms" in page.inner_text("#legend")
        shot = os.environ.get("CARDIAC_UNFOLD_SCREENSHOT")
        page.screenshot(path=shot or str(tmp_path / "live.png"))
        assert Path(shot or tmp_path / "live.png").stat().st_size > 10_000

        # responsive under a stream: 300 positions at 100/s while the page keeps drawing frames
        n0 = page.evaluate("window.cu.updates")

        def burst():
            with socket.create_connection(("127.0.0.1", srv.igtl_port), timeout=10) as sk:
                for k in range(300):
                    sk.sendall(igtl.encode_transform("burst", P[k % 10]))
                    time.sleep(0.01)

        th = threading.Thread(target=burst)
        th.start()
        frames = page.evaluate("""() => new Promise(done => {
            let n = 0; const t0 = performance.now();
            const f = () => { n++; performance.now() - t0 < 2000 ? requestAnimationFrame(f) : done(n); };
            requestAnimationFrame(f); })""")
        th.join(30)
        page.wait_for_function(f"window.cu.updates >= {n0 + 300}", timeout=30_000)
        # headless chromium draws at 60 frames/s; at least half of them on this shared machine
        assert frames >= 60, f"{frames} frames in 2 s while positions streamed"
