"""Why a pedestrian costs more in a bigger crowd: interaction counts and CPU time per stage.

Runs the throughput benchmark's scene (``benchmarks/crowd_throughput.py``: two counter-flowing
bands in a walled room, the 40 m room or ``--room matched``) exactly as it is timed there
(5 warm-up substeps, then ``--seconds`` of 0.05 s substeps), and every ``--every``-th substep
also

* counts, on the positions the model plans from, the sources its neighbour grid scans
  (``candidates``: the 3 x 3 cells around each pedestrian) and those within the model's
  interaction range (``pairs``: the social force's 2 m cutoff; ORCA's 4 m neighbour radius,
  of which it uses the 10 closest);
* reads the substep's Pymunk contacts (the world's contact list: pedestrian pairs and
  pedestrian-wall arbiters);
* times the model's kernel alone on that state (best of 3; it only writes a scratch buffer).

Every substep's CPU time (``time.thread_time``) is recorded, so per size the output gives
CPU ns per pedestrian and substep, split into the model (forces or ORCA, neighbour grid
included) and the rest of the substep (the Pymunk step, bodies in and out, wall check,
contact list, the Python of ``World.substep``), with the model's cost per pair and the rest's
cost per contact:

    python -m benchmarks.crowd_density --sizes 1000 4000 --rooms fixed matched \\
        --models social_force orca --json OUT
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numba  # noqa: E402
import numpy as np  # noqa: E402

from benchmarks.crowd_throughput import project_runner, room_side  # noqa: E402
from crowdsim.pedestrians.grid import build_grid, cell_of  # noqa: E402


@numba.njit(cache=True)
def count_interactions(position, velocity, active, dt, reach):
    """(candidates, pairs) summed over present pedestrians: the sources in the 3 x 3 grid cells
    (side ``reach``) around each one's planned position, and those within ``reach`` of it,
    as the models' kernels see them (planned positions: position + dt velocity)."""
    n = position.shape[0]
    pts = np.empty((n, 2))
    for i in range(n):
        pts[i, 0] = position[i, 0] + dt * velocity[i, 0] if active[i] else position[i, 0]
        pts[i, 1] = position[i, 1] + dt * velocity[i, 1] if active[i] else position[i, 1]
    origin, nx, ny, start, order = build_grid(pts, active, reach)
    reach2 = reach * reach
    candidates = 0
    pairs = 0
    for a in range(n):
        if not active[a]:
            continue
        cx, cy = cell_of(pts[a, 0], pts[a, 1], origin, nx, ny)
        for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
            for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
                g = gx * ny + gy
                for idx in range(start[g], start[g + 1]):
                    b = order[idx]
                    if b == a:
                        continue
                    candidates += 1
                    dx = pts[a, 0] - pts[b, 0]
                    dy = pts[a, 1] - pts[b, 1]
                    if dx * dx + dy * dy <= reach2:
                        pairs += 1
    return candidates, pairs


def _model_call(world):
    """A call of the world's model kernel on the current state (into scratch buffers)."""
    from crowdsim.pedestrians import orca, social_force

    crowd, model, dt = world.crowd, world.model, world.config.substep
    out = np.empty((crowd.n, 2))
    agents = world._agents[:0]
    arrived_at = np.full((crowd.n, 2), np.nan)  # scratch: the calls leave the model alone
    if model.name == "social_force":
        noise, k = np.zeros((crowd.n, 2)), model._kernel_params()
        return lambda: social_force.plan_velocities(
            crowd.position, crowd.velocity, crowd.radius, crowd.goal, crowd.speed, crowd.active,
            agents, world._segments4, True, dt, noise, k, out, arrived_at,
        )  # fmt: skip
    draws, k, stats = np.zeros((2, crowd.n)), model._kernel_params(), np.zeros(2)
    return lambda: orca.plan_velocities(
        crowd.position, crowd.velocity, crowd.radius, crowd.goal, crowd.speed, crowd.active,
        crowd.active, agents, world._segments4, True, dt, draws, k, out, stats, arrived_at,
    )  # fmt: skip


def _cpu(f) -> float:
    t0 = time.thread_time()
    f()
    return time.thread_time() - t0


def measure(n: int, model: str, room: str, seconds: float, every: int) -> dict:
    """Counts and CPU split of one run (see the module docstring)."""
    step, dt = project_runner(n, model, 0.05, room_side(n, room))
    world = step.func.__self__
    reach = world.model.params.cutoff if model == "social_force" else (
        world.model.params.neighbour_dist
    )  # fmt: skip
    for _ in range(5):
        step()
    model_call = _model_call(world)
    substeps = int(round(seconds / dt))
    total = 0.0
    rows = []  # (present, candidates, pairs, contacts, model CPU s, substep CPU s)
    for s in range(substeps):
        sample = s % every == 0
        if sample:
            crowd = world.crowd
            cand, pairs = count_interactions(crowd.position, crowd.velocity, crowd.active, dt,
                                             reach)  # fmt: skip
            present = int(crowd.active.sum())
            t_model = min(_cpu(model_call) for _ in range(3))
        t = _cpu(step)
        total += t
        if sample:
            contacts = int(world._counts[2] + world._counts[3])  # ped-ped, ped-wall arbiters
            rows.append((present, cand, pairs, contacts, t_model, t))
    r = np.array(rows, float)
    present = r[:, 0].sum()
    model_s, substep_s = r[:, 4].sum(), r[:, 5].sum()
    rest_s = substep_s - model_s
    return {
        "n": n, "model": model, "room": room, "side_m": room_side(n, room),
        "substeps": substeps, "cpu_s": total,
        "ns_per_ped_substep": 1e9 * total / (substeps * n),
        "candidates_per_ped": r[:, 1].sum() / present,
        "pairs_per_ped": r[:, 2].sum() / present,
        "contacts_per_ped": r[:, 3].sum() / present,
        "model_share": model_s / substep_s,
        "model_ns_per_ped": 1e9 * model_s / present,
        "rest_ns_per_ped": 1e9 * rest_s / present,
        "model_ns_per_pair": 1e9 * model_s / max(r[:, 2].sum(), 1.0),
        "model_ns_per_candidate": 1e9 * model_s / max(r[:, 1].sum(), 1.0),
        "rest_ns_per_contact": 1e9 * rest_s / r[:, 3].sum() if r[:, 3].sum() else None,
    }  # fmt: skip


COLUMNS = (
    ("ns_per_ped_substep", "CPU ns / ped / substep", "{:.0f}"),
    ("candidates_per_ped", "candidates / ped", "{:.1f}"),
    ("pairs_per_ped", "pairs / ped", "{:.1f}"),
    ("contacts_per_ped", "contacts / ped", "{:.3f}"),
    ("model_share", "model share", "{:.0%}"),
    ("model_ns_per_ped", "model ns / ped", "{:.0f}"),
    ("model_ns_per_pair", "model ns / pair", "{:.1f}"),
    ("rest_ns_per_ped", "rest ns / ped", "{:.0f}"),
    ("rest_ns_per_contact", "rest ns / contact", "{:.0f}"),
)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[1000, 4000])
    parser.add_argument("--rooms", nargs="+", choices=("fixed", "matched"), default=["fixed"])
    parser.add_argument("--models", nargs="+", choices=("social_force", "orca"),
                        default=["social_force"])  # fmt: skip
    parser.add_argument("--seconds", type=float, default=10.0, help="simulated s per run")
    parser.add_argument("--every", type=int, default=10, help="count and time every k-th")
    parser.add_argument("--json", type=Path)
    args = parser.parse_args(argv)
    results = []
    for model in args.models:
        for room in args.rooms:
            for n in args.sizes:
                if room == "matched" and n == 1000 and "fixed" in args.rooms:
                    continue  # the same scene as the fixed room's
                results.append(measure(n, model, room, args.seconds, args.every))
                row = results[-1]
                cells = " | ".join("-" if row[key] is None else fmt.format(row[key])
                                   for key, _, fmt in COLUMNS)  # fmt: skip
                print(f"| {model} | {room} | {n} | {cells} |", flush=True)
    print("| model | room | N | " + " | ".join(title for _, title, _ in COLUMNS) + " |")
    if args.json:
        payload = {"uptime": os.getloadavg(), "results": results}
        args.json.write_text(json.dumps(payload, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
