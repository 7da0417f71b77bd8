"""The social-force kernel's two-pass pair loop (branch-free scan, then the sum over the
list) gives bitwise the forces of the one-pass loop it replaced: the same pairs, summed in the
same order under the same fastmath flags. Checked on crowds sparse and dense enough (40+
neighbours each) that a vectorised, reordered sum would change the last bits."""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from crowdsim.pedestrians import SocialForceParams
from crowdsim.pedestrians.grid import build_grid, cell_of, closest_on_segment
from crowdsim.pedestrians.social_force import KERNEL_FASTMATH, _accelerations
from crowdsim.world import Obstacles


@numba.njit(fastmath=KERNEL_FASTMATH, error_model="numpy")
def _one_pass(
    pos, vel, pref, active, sources, seg, tau, v0, sigma, step_time, u0, r_wall, cos_phi, c_behind,
    cutoff, wall_cutoff,
):  # fmt: skip
    """The kernel before issue 20's third round: one loop over the 3 x 3 cells' sources."""
    n = pos.shape[0]
    m = sources.shape[0]
    valid = np.ones(m, np.bool_)
    for j in range(n):
        valid[j] = active[j]
    origin, nx, ny, start, order = build_grid(sources, valid, cutoff)
    k_all = order.size
    sx, sy = np.empty(k_all), np.empty(k_all)
    syx, syy, ss = np.empty(k_all), np.empty(k_all), np.empty(k_all)
    for idx in range(k_all):
        b = order[idx]
        sx[idx] = sources[b, 0]
        sy[idx] = sources[b, 1]
        yx = sources[b, 2] * step_time
        yy = sources[b, 3] * step_time
        syx[idx] = yx
        syy[idx] = yy
        ss[idx] = math.sqrt(yx * yx + yy * yy)
    acc = np.zeros((n, 2))
    cut2 = cutoff * cutoff
    for a in range(n):
        if not active[a]:
            continue
        px = pos[a, 0]
        py = pos[a, 1]
        ax = (pref[a, 0] - vel[a, 0]) / tau
        ay = (pref[a, 1] - vel[a, 1]) / tau
        pn = math.sqrt(pref[a, 0] ** 2 + pref[a, 1] ** 2)
        ex = pref[a, 0] / pn if pn > 1e-9 else 0.0
        ey = pref[a, 1] / pn if pn > 1e-9 else 0.0
        cx, cy = cell_of(px, py, origin, nx, ny)
        gy0 = max(cy - 1, 0)
        gy1 = min(cy + 1, ny - 1)
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            for idx in range(start[gx * ny + gy0], start[gx * ny + gy1 + 1]):
                if order[idx] == a:
                    continue
                rx = px - sx[idx]
                ry = py - sy[idx]
                r2 = rx * rx + ry * ry
                if r2 > cut2 or r2 < 1e-18:
                    continue
                r1 = math.sqrt(r2)
                yx = syx[idx]
                yy = syy[idx]
                s = ss[idx]
                qx = rx - yx
                qy = ry - yy
                r2n = math.sqrt(qx * qx + qy * qy)
                sumr = r1 + r2n
                bb2 = sumr * sumr - s * s
                if bb2 < 1e-12:
                    bb2 = 1e-12
                bsemi = 0.5 * math.sqrt(bb2)
                if r2n < 1e-9:
                    r2n = 1e-9
                mag = (v0 / sigma) * math.exp(-bsemi / sigma) * sumr / (4.0 * bsemi)
                fx = mag * (rx / r1 + qx / r2n)
                fy = mag * (ry / r1 + qy / r2n)
                w = 1.0
                if -(ex * rx + ey * ry) < r1 * cos_phi:
                    w = c_behind
                ax += w * fx
                ay += w * fy
        for k in range(seg.shape[0]):
            qx, qy = closest_on_segment(px, py, seg[k])
            dx = px - qx
            dy = py - qy
            d = math.sqrt(dx * dx + dy * dy)
            if d > wall_cutoff or d < 1e-9:
                continue
            mag = (u0 / r_wall) * math.exp(-d / r_wall)
            ax += mag * dx / d
            ay += mag * dy / d
        acc[a, 0] = ax
        acc[a, 1] = ay
    return acc


@pytest.mark.parametrize("n, side", [(60, 12.0), (400, 12.0), (1600, 24.0)])
def test_two_pass_kernel_is_bitwise_the_one_pass_loop(n, side) -> None:
    rng = np.random.default_rng(n)
    pos = rng.uniform(0.3, side - 0.3, (n, 2))
    pos[1] = pos[0]  # a coincident pair: skipped by both
    vel = rng.normal(0.0, 1.0, (n, 2))
    pref = rng.normal(0.0, 1.3, (n, 2))
    active = rng.random(n) > 0.05
    robots = np.array([[side / 2, side / 2, 0.5, -0.2]])
    sources = np.ascontiguousarray(np.concatenate([np.concatenate([pos, vel], 1), robots]))
    seg = np.ascontiguousarray(Obstacles.box(0, 0, side, side).all_segments().reshape(-1, 4))
    p = SocialForceParams()
    args = (
        pos, vel, pref, active, sources, seg, p.tau, p.v0, p.sigma, p.step_time, p.u0,
        p.r_wall, math.cos(math.radians(p.phi_deg)), p.c_behind, p.cutoff, p.wall_cutoff,
    )  # fmt: skip
    got = _accelerations(*args)
    want = _one_pass(*args)
    assert np.array_equal(got, want)
    assert np.abs(got).max() > 0  # forces were computed
