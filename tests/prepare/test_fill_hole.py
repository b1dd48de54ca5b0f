"""fill_hole: a flat ear-clipped fill that covers the hole once, or a clear refusal."""

from __future__ import annotations

import numpy as np
import pytest

from cardiac_unfold.errors import MeshError
from cardiac_unfold.prepare.cut import fill_hole


def _plane_areas(V, loop, T):
    """Signed areas of the fill's triangles and of the loop, both seen along the loop's best-fit
    plane's normal (computed here independently of the module: SVD of the centred loop)."""
    P = V[loop]
    c = P.mean(axis=0)
    n = np.linalg.svd(P - c)[2][2]
    e1 = np.linalg.svd(P - c)[2][0]
    e2 = np.cross(n, e1)
    Q = np.c_[(V - c) @ e1, (V - c) @ e2]

    def cross(a, b, d):
        return 0.5 * (
            (b[:, 0] - a[:, 0]) * (d[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (d[:, 0] - a[:, 0])
        )

    tri = cross(Q[T[:, 0]], Q[T[:, 1]], Q[T[:, 2]])
    nxt = np.roll(loop, -1)
    poly = 0.5 * np.sum(Q[loop, 0] * Q[nxt, 1] - Q[nxt, 0] * Q[loop, 1])
    return tri, poly


def _simple_on_grid(xy) -> bool:
    """Exact test (integer coordinates): no two non-adjacent edges of the polygon cross or touch,
    and no two adjacent ones fold back onto each other."""
    P = [tuple(int(v) for v in p) for p in xy]
    k = len(P)

    def orient(a, b, c):
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    def on(a, b, c):
        return min(a[0], b[0]) <= c[0] <= max(a[0], b[0]) and min(a[1], b[1]) <= c[1] <= max(
            a[1], b[1]
        )

    def meet(a, b, c, d):
        o = orient(a, b, c), orient(a, b, d), orient(c, d, a), orient(c, d, b)
        if o[0] * o[1] < 0 and o[2] * o[3] < 0:
            return True
        return any(
            oi == 0 and on(*seg, q)
            for oi, seg, q in zip(o, ((a, b), (a, b), (c, d), (c, d)), (c, d, a, b), strict=True)
        )

    for i in range(k):
        a, b, c = P[i - 1], P[i], P[(i + 1) % k]
        if (
            orient(a, b, c) == 0
            and (c[0] - b[0]) * (a[0] - b[0]) + (c[1] - b[1]) * (a[1] - b[1]) > 0
        ):
            return False  # a spike: the outline runs back along itself
        for j in range(i + 2, k):
            if (i == 0 and j == k - 1) or not meet(P[i], P[(i + 1) % k], P[j], P[(j + 1) % k]):
                continue
            return False
    return True


def _star(seed, k, *, grid=False):
    """A non-convex polygon of k vertices at sorted angles, gaps < 180°, random radii 2–10 mm: it
    is star-shaped about the origin, hence simple; lifted onto the cap z = 0.02 (x² + y²) (mm),
    or (``grid``) rounded to a 1 mm grid in z = 0."""
    rng = np.random.default_rng(seed)
    gaps = rng.uniform(0.5, 1.0, k)
    th = 2 * np.pi * np.cumsum(gaps) / gaps.sum()
    r = rng.uniform(2.0, 10.0, k)
    xy = np.c_[r * np.cos(th), r * np.sin(th)]
    if grid:  # flat, on a 1 mm grid: collinear runs, vertices on would-be diagonals, exact tests
        return np.c_[np.round(xy), np.zeros(k)]
    return np.c_[xy, 0.02 * (xy**2).sum(axis=1)]


@pytest.mark.parametrize("grid", [False, True])
def test_non_convex_holes_are_covered_exactly_once(grid):
    # 200 seeded holes (seeds 0–199) of 5–40 vertices. A valid triangulation of the projected
    # polygon has k − 2 triangles of one orientation whose areas add up to the polygon's: overlaps
    # would add area, folds would have the other sign, slivers of zero area count as failures.
    for seed in range(200):
        k = 5 + seed % 36
        V = _star(seed, k, grid=grid)
        loop = np.arange(k)
        if grid and not _simple_on_grid(V[:, :2]):
            # rounding merged vertices or made the outline touch itself (39 of the 200): refused
            with pytest.raises(MeshError, match="cannot fill"):
                fill_hole(V, loop)
            continue
        T = fill_hole(V, loop)
        assert T.shape == (k - 2, 3)
        tri, poly = _plane_areas(V, loop[::-1], T)
        assert np.all(np.sign(tri) == np.sign(poly)), seed
        assert np.abs(tri).min() > 1e-9 * abs(poly), seed
        # the areas sum to the polygon's up to round-off (~1e-16 · k · 100 mm²)
        assert np.abs(tri).sum() == pytest.approx(abs(poly), rel=1e-9), seed
        # the fill is glued on the other side of the boundary: each loop edge (a, b) appears
        # reversed, (b, a), in exactly one new triangle
        he = {(int(a), int(b)) for t in T for a, b in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0]))}
        assert all((int(b), int(a)) in he for a, b in zip(loop, np.roll(loop, -1), strict=True))


def test_a_diagonal_through_a_vertex_is_not_an_ear():
    # The triangle A(0,0) B(2,-2) C(4,0) with D(2,0) on its edge CA: corner B is convex but its
    # triangle holds D on its diagonal, so clipping it would leave the collinear sliver A, C, D.
    V = np.array([[0.0, 0, 0], [2, -2, 0], [4, 0, 0], [2, 0, 0]])
    for shift in range(4):
        loop = np.roll(np.arange(4), shift)
        T = fill_hole(V, loop)
        tri, poly = _plane_areas(V, loop[::-1], T)
        assert np.abs(tri).min() > 1e-9 and np.abs(tri).sum() == pytest.approx(4.0)


def _c_shaped_hole(m=12, R=5.0, span_deg=300.0):
    """A hole curled 300° around a vessel of radius 5 mm, 1 mm wide at one end and 4 mm at the
    other (a simple loop in 3D). Seen along its best-fit plane's normal the two long edges cross,
    so no flat fill of it can avoid overlapping triangles."""
    th = np.radians(np.linspace(0.0, span_deg, m))
    lo = np.c_[R * np.cos(th), R * np.sin(th), np.zeros(m)]
    hi = np.c_[R * np.cos(th), R * np.sin(th), 1.0 + 3.0 * th / th[-1]][::-1]
    return np.r_[lo, hi]


def test_a_hole_that_folds_over_itself_is_refused_not_overlapped():
    # The former fallback clipped a corner when no ear existed: on this hole its 22 triangles had
    # projected areas of both signs summing to 87 mm² over a 2 mm² outline.
    V = _c_shaped_hole()
    with pytest.raises(
        MeshError,
        match=r"cannot fill the 24-vertex hole .*crosses itself.*"
        r"--fill-holes-below",
    ):
        fill_hole(V, np.arange(len(V)))


def test_a_hole_with_no_area_is_refused():
    V = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [1, 0, 0.0]])
    with pytest.raises(MeshError, match="encloses no area"):
        fill_hole(V, np.arange(4))


def test_tiny_loops():
    V = np.eye(3)
    assert fill_hole(V, np.arange(2)).shape == (0, 3)
    np.testing.assert_array_equal(fill_hole(V, np.arange(3)), [[2, 1, 0]])
    # a collinear 3-vertex loop (left by a removed zero-area triangle) gets its triangle back
    np.testing.assert_array_equal(
        fill_hole(np.c_[np.arange(3.0), np.zeros((3, 2))], [0, 1, 2]), [[2, 1, 0]]
    )
