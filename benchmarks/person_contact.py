"""A pedestrian's push on a MuJoCo Digit, tick by tick: who touched which robot geom, how hard,
and what the robot was doing (a diagnosis of falls after person_hit_robot, issue 22).

Runs the scenario with ``crowdsim.runner.run_episode`` and, for one robot, records at every
1 ms physics tick the contacts between pedestrian capsules and robot geoms
(``mj_contactForce``, as the force on the robot), the feet on the floor, the pelvis velocity
and the pedestrian servo's force (``qfrc_applied``, bounded by ``mu m g``). Reports the
contact's span, impulse and peak until the robot fell (falling onto the person is not the
push), split between legs/feet and torso/arms, the vertical force on the legs, whether the
servo was saturated, and the robot's fall. The ticks are stepped one
at a time (``DigitSim.advance`` per tick; the run's results are those of a plain run).

Also reported: the persons' vertical load (their floor contact and the vertical force
between them and the robot; persons stand on the floor, robot/crowd_bodies.py) and the
vertical force on the robot's legs against ``m g`` plus the servo's push at that tick.
``--no-contact`` (a counterfactual, not the model) takes the persons out of MuJoCo's
collisions with the robot (the crowd still sees the robot in Pymunk).

    CROWDSIM_DATA=DIR python -m benchmarks.person_contact scenarios/zara1_four_robots.yaml \\
        --robot digit_3 --duration 1.6 [--no-contact]
"""

from __future__ import annotations

import argparse
import json
import sys

import mujoco
import numpy as np

LEGS = ("shin", "foot", "ankle", "thigh", "knee", "toe", "hip")


def _record(sim, rows: list[dict]) -> None:  # noqa: ANN001 - robot.sim.DigitSim
    m, d = sim.model, sim.data
    force, legs, feet, f6, slots = np.zeros(3), np.zeros(3), [], np.zeros(6), set()
    for i in range(d.ncon):
        c = d.contact[i]
        g1, g2 = int(c.geom1), int(c.geom2)
        if sim.map.floor in (g1, g2):
            other = g2 if g1 == sim.map.floor else g1
            if other in sim._foot_geom_set:
                feet.append(mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, other))
        if g1 not in sim._slot_of_geom and g2 not in sim._slot_of_geom:
            continue
        robot = g2 if g1 in sim._slot_of_geom else g1
        if robot not in sim._robot_geom_set:
            continue
        slots.add(sim._slot_of_geom[g1 if robot == g2 else g2])
        mujoco.mj_contactForce(m, d, i, f6)
        f = np.asarray(c.frame).reshape(3, 3).T @ f6[:3]  # on geom2, from geom1
        f = -f if robot == g1 else f
        force += f
        if any(k in mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, robot) for k in LEGS):
            legs += f
    peds, near = sim.peds, sorted(slots)
    servo = np.hypot(*d.qfrc_applied[peds.dofs[near]].reshape(-1, 2).T)  # the touching ones
    rows.append({"t": float(d.time), "xy": d.qpos[:2].copy(), "force": force, "legs": legs,
                 "feet": sorted(set(feet)), "v": d.qvel[:2].copy(),
                 "saturated": bool(np.any(servo >= 0.999 * peds.force_limit[near])),
                 # the most the touching persons may bear down with: weight + traction push
                 "bound": float(peds.weight[near].sum() + servo.sum()),
                 "floor_load": float(peds.floor_load[near].sum()),
                 "lift": float(peds.heights(d)[near].max(initial=0.0)),
                 "fell": sim.fell, "why": sim.fall_reason})  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario")
    parser.add_argument("--robot", required=True, help="the robot id to watch")
    parser.add_argument("--duration", type=float, default=2.0)
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--no-contact", action="store_true")
    parser.add_argument("--trace", help="write the watched robot's ticks to this .csv")
    args = parser.parse_args(argv)

    import robot.crowd_bodies as bodies
    import robot.sim as sim_module
    from crowdsim.runner import run_episode
    from crowdsim.scenario import load_scenario

    add_slots = bodies.add_pedestrian_slots

    def slots(spec, n, *a, **k) -> None:  # noqa: ANN001, ANN002, ANN003
        add_slots(spec, n, *a, **k)
        for i in range(n):
            if args.no_contact:  # the floor pair stays: they still stand
                g = spec.geom(f"pedestrian_{i}_geom")
                g.contype, g.conaffinity = 0, 0

    sim_module.add_pedestrian_slots = slots
    sims: dict[int, list[dict]] = {}
    advance = sim_module.DigitSim.advance

    def ticked(self, dt: float) -> None:  # noqa: ANN001
        for _ in range(int(round(dt / self.model.opt.timestep))):
            advance(self, self.model.opt.timestep)
            _record(self, sims.setdefault(id(self), []))

    sim_module.DigitSim.advance = ticked
    sc = load_scenario(args.scenario, [])
    res = run_episode(sc, seed=args.seed, duration=args.duration)
    robots = res.metrics["robots"]
    if args.robot not in robots:
        print(f"--robot {args.robot}: not in the scenario ({', '.join(robots)})", file=sys.stderr)
        return 2
    start = res.record.robots[args.robot].com[0]  # the watched robot's sim: the one there
    rows = min(sims.values(), key=lambda rs: float(np.linalg.norm(rs[0]["xy"] - start)))
    r = robots[args.robot]
    out: dict = {"robot": args.robot, "fall_time": r["fall_time"],
                 "events": r["collisions"]["events"]}  # fmt: skip
    touched = [k for k, row in enumerate(rows) if np.any(row["force"] != 0)]
    on = [k for k in touched if not rows[k]["fell"]]  # the push: until the robot fell
    out["contact_ticks_after_fall"] = len(touched) - len(on)
    if on:
        c = [rows[k] for k in on]
        f = np.array([row["force"] for row in c])
        legs = np.array([row["legs"] for row in c])
        first = rows[on[0]]
        out.update({
            "contact_sim_time": [first["t"], rows[on[-1]]["t"]], "contact_ticks": len(on),
            "impulse_xy_Ns": (f[:, :2].sum(0) * 1e-3).round(1).tolist(),
            "impulse_xy_legs_Ns": (legs[:, :2].sum(0) * 1e-3).round(1).tolist(),
            "peak_horizontal_N": float(np.linalg.norm(f[:, :2], axis=1).max().round()),
            "legs_vertical_N_median_min": [float(np.median(legs[:, 2]).round()),
                                           float(legs[:, 2].min().round())],
            "robot_vertical_N_median_min": [float(np.median(f[:, 2]).round()),
                                            float(f[:, 2].min().round())],
            # down force over the touching persons' weight + push, largest tick
            "down_over_weight_plus_push_max": round(max(float(-row["force"][2] / row["bound"])
                                                        for row in c), 3),
            "persons_floor_load_N_median_min": [
                float(np.median([row["floor_load"] for row in c]).round()),
                round(min(row["floor_load"] for row in c))],
            "persons_lift_m_max": round(max(row["lift"] for row in c), 4),
            "servo_saturated_ticks": int(sum(row["saturated"] for row in c)),
            "at_first_contact": {"feet_on_floor": first["feet"],
                                 "pelvis_velocity": first["v"].round(2).tolist()},
        })  # fmt: skip
    if args.trace:
        keys = ("t", "force", "legs", "bound", "floor_load", "lift", "saturated", "fell")
        table = np.array([np.hstack([row[k] for k in keys]).astype(float) for row in rows])
        head = "t,fx,fy,fz,legs_x,legs_y,legs_z,bound,floor_load,lift,saturated,fell"
        np.savetxt(args.trace, table, delimiter=",", header=head, comments="", fmt="%.6g")
    fell = next((row for row in rows if row["fell"]), None)
    out["fall"] = None if fell is None else {"sim_time": fell["t"], "reason": fell["why"]}
    print(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
