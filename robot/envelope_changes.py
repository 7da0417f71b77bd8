"""The envelope's trials of commands that change every step, and the change bounds they give.

A re-planning MPC changes its commands every step; commands flipping sign every step fell in
MuJoCo inside the region that held and stepped commands had measured. At each speed's corner
of that region (:func:`change_cells`) Digit walks the change modes of robot/envelope.py
(``flipped``, ``random``) under each candidate bound of ``EnvelopeGrid.change_rates`` on the
change per step of the heading change and the lateral speed (:func:`measure_changes`);
:func:`change_bounds` gives, per speed, the largest that held, and :func:`with_change_bounds`
puts them into the region (robot/limits.py's ``dth_change_bound`` and
``v_lat_change_bound``; the MPC's rows: robot/mpc/rate_rows.py).

Example:
    >>> from robot.envelope import REGION_GRID
    >>> from robot.limits import REGION
    >>> len(change_cells(REGION, REGION_GRID)) // len(REGION_GRID.change_rates)
    16
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from multiprocessing import get_context

from robot.envelope import EnvelopeGrid, run_cell
from robot.limits import LocomotionLimits, SpeedBound

STAIR = 0.01  # m/s: the width of the change bounds' steps next to the measured speeds


def change_cells(
    limits: LocomotionLimits, grid: EnvelopeGrid, changes: list[dict] | None = None
) -> list[tuple[float, float, float, str, int, float]]:
    """(v, dth, v_lat, mode, seed, rate) of the changing trials: every grid speed inside the
    region at its corner (f(v), g(v)) (the held and stepped trials' safe box there, or the
    smaller one of :func:`shrink_corners`), each candidate rate, the change modes on their
    seeds in turn; with ``changes``, only the speeds whose corner has no trials there yet."""
    if grid.change_rates is None or limits.dth_bound is None:
        return []
    speeds = [v for v in limits.dth_bound.speeds if limits.v_sag_min - 0.05 <= v]
    if changes is not None:
        speeds = [v for v in speeds if not _at_corner(changes, limits, v)]
    out = []
    for v in speeds:
        d, vl = float(limits.dth_limit(v)), float(limits.v_lat_limit(v))
        for rate in grid.change_rates:
            for i, mode in enumerate(grid.change_modes):
                seed = grid.change_seeds[i % len(grid.change_seeds)]
                out.append((v, d, vl, mode, seed, rate))
    return out


def _at_corner(changes: list[dict], limits: LocomotionLimits, v: float) -> list[dict]:
    """The changing trials at speed ``v`` walked at ``limits``' corner there (records without
    a corner count as at it)."""
    return _at(changes, v, float(limits.dth_limit(v)), float(limits.v_lat_limit(v)))


def _at(changes: list[dict], v: float, d: float, vl: float) -> list[dict]:
    return [t for t in changes if t["v_sag"] == v and abs(t.get("dth", d) - d) < 1e-9
            and abs(t.get("v_lat", vl) - vl) < 1e-9]  # fmt: skip


def _best_rate(trials: list[dict], grid: EnvelopeGrid) -> float:
    """The largest candidate rate under which ``trials``, and those of every smaller one,
    held (0 where none did)."""
    best = 0.0
    for r in sorted(grid.change_rates or ()):
        if any(t["fell"] for t in trials if t["rate"] <= r):
            break
        best = r
    return best


def shrink_corners(
    limits: LocomotionLimits, changes: list[dict], rows: list[dict], grid: EnvelopeGrid
) -> LocomotionLimits:
    """``limits`` with, at each speed whose changing trials fell under every candidate rate at
    its corner, the next smaller safe corner of the held and stepped trials (a box whose every
    corner inside held, as :func:`robot.envelope.safe_region` takes them; by heading change,
    then lateral speed), as long as the trials there are in ``changes`` and fell too: a
    re-planning MPC at that speed gets a smaller turn and side-step instead of none of the
    speed. Speeds with a corner not measured yet stop there (:func:`change_cells` with
    ``changes`` lists them)."""
    if limits.dth_bound is None or limits.v_lat_bound is None or grid.change_rates is None:
        return limits
    safe: dict[tuple[float, float, float], bool] = {}
    for r in rows:
        key = (r["v_sag"], r["dth"], r["v_lat"])
        safe[key] = safe.get(key, True) and r["falls"] == 0
    pairs = grid.pairs()
    speeds = list(limits.dth_bound.speeds)
    f, g = list(limits.dth_bound.values), list(limits.v_lat_bound.values)
    for i, v in enumerate(speeds):
        while True:
            here = _at(changes, v, f[i], g[i])
            if v <= 0.0 or not here or _best_rate(here, grid) > 0.0:
                break
            boxes = [(d, vl) for d, vl in pairs if (d, vl) < (f[i], g[i])
                     and all(safe.get((v, dd, ll), False)
                             for dd, ll in pairs if dd <= d and ll <= vl)]  # fmt: skip
            if not boxes:
                break
            f[i], g[i] = (round(grid.margin * x, 4) for x in max(boxes))
    if f == list(limits.dth_bound.values) and g == list(limits.v_lat_bound.values):
        return limits
    return replace(
        limits,
        dth_max=max(f),
        v_lat_max=max(g),
        dth_bound=SpeedBound(tuple(speeds), tuple(f)),
        v_lat_bound=SpeedBound(tuple(speeds), tuple(g)),
    )


def measure_changes(
    limits: LocomotionLimits,
    grid: EnvelopeGrid,
    workers: int = 1,
    progress: Callable[[dict], None] | None = None,
    changes: list[dict] | None = None,
) -> list[dict]:
    """Run :func:`change_cells` (with ``changes``: the corners not measured yet); one record
    per trial, with its ``rate``."""
    cells = change_cells(limits, grid, changes)
    jobs = [(v, d, vl, mode, seed, grid.duration, (rate, rate), grid.params())
            for v, d, vl, mode, seed, rate in cells]  # fmt: skip
    out: list[dict] = []
    if workers <= 1:
        results = (run_cell(job) for job in jobs)
    else:
        pool = get_context("spawn").Pool(workers)
        results = pool.imap(run_cell, jobs)
    for cell, rec in zip(cells, results, strict=True):
        rec["rate"] = cell[5]
        out.append(rec)
        if progress:
            progress(rec)
    if workers > 1:
        pool.close()
    return out


def change_bounds(
    changes: list[dict], grid: EnvelopeGrid, limits: LocomotionLimits | None = None
) -> tuple[SpeedBound, SpeedBound] | None:
    """Per measured speed, the largest candidate rate under which the changing trials, and
    those of every smaller candidate, held (x ``grid.margin``; 0 where none held: no change
    at that speed); the same value bounds the heading change (rad) and the lateral speed
    (m/s).  Between two measured speeds the bound is the smaller of their two values (a
    staircase: a linear blend would allow, just below a speed where a rate fell, nearly
    that rate), with ramps of ``STAIR`` m/s next to the measured speeds."""
    if not changes or grid.change_rates is None:
        return None
    speeds = sorted({t["v_sag"] for t in changes})
    values = []
    for v in speeds:
        here = [t for t in changes if t["v_sag"] == v]
        if limits is not None and limits.dth_bound is not None:  # the trials at its corner
            here = _at_corner(here, limits, v)
        # none walked at this corner: no change allowed (shrink_corners moved it there)
        best = _best_rate(here, grid) if here else 0.0
        values.append(round(grid.margin * best, 4))
    knots: list[tuple[float, float]] = []
    for i, (v, r) in enumerate(zip(speeds, values, strict=True)):
        knots.append((v, r))
        if i + 1 < len(speeds):
            nxt_v, nxt_r = speeds[i + 1], values[i + 1]
            if nxt_r < r:  # falls: down just above this speed
                knots.append((round(v + STAIR, 4), nxt_r))
            elif nxt_r > r:  # rises: up just below the next speed
                knots.append((round(nxt_v - STAIR, 4), r))
    bound = SpeedBound(tuple(k[0] for k in knots), tuple(k[1] for k in knots))
    return bound, bound


def with_change_bounds(
    region: LocomotionLimits, changes: list[dict], grid: EnvelopeGrid
) -> LocomotionLimits:
    """``region`` with the change bounds of :func:`change_bounds` (unchanged without them),
    its top speed cut to the last measured speed up from standing at which some change held:
    above it commands that change every step fell at every candidate rate, and a planner
    re-plans every step."""
    bounds = change_bounds(changes, grid, region)
    if bounds is None:
        return region
    speeds, values = bounds[0].speeds, bounds[0].values
    top = region.v_sag_max
    for v, r in zip(speeds, values, strict=True):
        if v > 0.0 and r <= 0.0:
            top = min(top, max(u for u in speeds if u < v))
            break
    modes = "+".join(grid.change_modes)
    return replace(
        region,
        v_sag_max=round(min(region.v_sag_max, top), 3),
        dth_change_bound=bounds[0],
        v_lat_change_bound=bounds[1],
        source=f"{region.source}; change per step by speed from {modes} trials at each "
        f"speed's corner, candidates {', '.join(f'{r:g}' for r in grid.change_rates or ())}; "
        f"top speed {min(region.v_sag_max, top):g} m/s (above it a changing trial fell at "
        "every candidate rate)",
    )
