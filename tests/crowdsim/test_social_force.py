"""Social force: head-on pedestrians pass each other; walls repel; parameters validated; the
grid kernel equals an all-pairs reference."""

from __future__ import annotations

import numpy as np
import pytest

from crowdsim.errors import UserError
from crowdsim.pedestrians import CrowdState, SocialForce, SocialForceParams, Surroundings
from crowdsim.pedestrians.base import Clock, Drive, PedestrianModel, preferred_velocity
from crowdsim.pedestrians.social_force import _accelerations
from crowdsim.world import Obstacles, World


def test_head_on_pedestrians_pass_each_other() -> None:
    # exactly head-on on the corridor axis, 10 m apart, in a 3 m wide corridor
    crowd = CrowdState.create([[1.0, 1.5], [11.0, 1.5]], [[11.0, 1.5], [1.0, 1.5]])
    world = World(crowd, SocialForce(), Obstacles.box(0, 0, 12, 3), n_robots=0)
    world.reset(np.random.default_rng(0))
    closest, contacts = np.inf, 0
    for _ in range(30):
        contacts += len(world.step().ped_ped)
        p = world.crowd.position
        closest = min(closest, float(np.linalg.norm(p[0] - p[1])))
    p = world.crowd.position
    assert p[0, 0] > 9.0 and p[1, 0] < 3.0  # each reached the other side
    assert contacts == 0 and closest > 0.5  # they passed without touching


def test_walls_repel() -> None:
    crowd = CrowdState.create([[0.5, 0.3]], [[5.0, 0.3]])
    wall = np.array([[[0.0, 0.0], [6.0, 0.0]]])
    v = SocialForce().velocities(crowd, Surroundings(wall, np.zeros((0, 5))), 0.05)
    assert v[0, 1] > 0  # pushed away from the wall at y = 0


def test_robot_is_a_source_of_repulsion() -> None:
    crowd = CrowdState.create([[0.0, 0.0]], [[5.0, 0.0]])
    robot = Surroundings(np.zeros((0, 2, 2)), np.array([[1.0, 0.1, 0.0, 0.0, 0.3]]))
    alone = SocialForce().velocities(crowd, Surroundings.empty(), 0.05)
    near = SocialForce().velocities(crowd, robot, 0.05)
    assert near[0, 0] < alone[0, 0] and near[0, 1] < 0


def test_bad_parameters_are_user_errors() -> None:
    with pytest.raises(UserError, match="allowed"):
        SocialForce({"tua": 0.5})
    with pytest.raises(UserError, match="positive"):
        SocialForce({"tau": 0.0})


def _reference_accelerations(pos, vel, pref, sources, seg, p: SocialForceParams) -> np.ndarray:
    """Helbing & Molnar's social force, all pairs in numpy (no grid, no fastmath)."""
    r = pos[:, None, :] - sources[None, :, :2]  # (n, m, 2) from each source to a
    y = sources[None, :, 2:4] * p.step_time
    r1 = np.linalg.norm(r, axis=-1)
    q = r - y
    r2n = np.linalg.norm(q, axis=-1)
    s = np.linalg.norm(y, axis=-1)
    bsemi = 0.5 * np.sqrt(np.maximum((r1 + r2n) ** 2 - s**2, 1e-12))
    with np.errstate(divide="ignore", invalid="ignore"):
        mag = (p.v0 / p.sigma) * np.exp(-bsemi / p.sigma) * (r1 + r2n) / (4 * bsemi)
        f = mag[..., None] * (r / r1[..., None] + q / np.maximum(r2n, 1e-9)[..., None])
        e = pref / np.linalg.norm(pref, axis=1, keepdims=True)
    seen = -(e[:, None, :] * r).sum(-1) >= r1 * np.cos(np.radians(p.phi_deg))
    w = np.where(seen, 1.0, p.c_behind)
    near = (r1 <= p.cutoff) & (r1 > 1e-9)
    acc = (pref - vel) / p.tau + np.where(near[..., None], w[..., None] * f, 0.0).sum(1)
    a, b = seg[None, :, :2], seg[None, :, 2:]
    ab = b - a
    t = np.clip(((pos[:, None] - a) * ab).sum(-1) / (ab * ab).sum(-1), 0, 1)
    dvec = pos[:, None] - (a + t[..., None] * ab)
    d = np.linalg.norm(dvec, axis=-1)
    wall = (p.u0 / p.r_wall) * np.exp(-d / p.r_wall)
    use = d <= p.wall_cutoff
    return acc + np.where(use[..., None], wall[..., None] * dvec / d[..., None], 0.0).sum(1)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_kernel_matches_an_all_pairs_reference(seed) -> None:
    """The grid kernel (fastmath, cell-ordered sources) gives the all-pairs force to 1e-9."""
    rng = np.random.default_rng(seed)
    n, side = 300, 12.0
    pos = rng.uniform(0.3, side - 0.3, (n, 2))
    vel = rng.normal(0.0, 1.0, (n, 2))
    pref = rng.normal(0.0, 1.3, (n, 2))
    robots = np.array([[side / 2, side / 2, 0.5, -0.2]])
    sources = np.ascontiguousarray(np.concatenate([np.concatenate([pos, vel], 1), robots]))
    seg = np.ascontiguousarray(Obstacles.box(0, 0, side, side).all_segments().reshape(-1, 4))
    p = SocialForceParams()
    got = _accelerations(
        pos, vel, pref, np.ones(n, bool), sources, seg, p.tau, p.v0, p.sigma, p.step_time,
        p.u0, p.r_wall, np.cos(np.radians(p.phi_deg)), p.c_behind, p.cutoff, p.wall_cutoff,
    )  # fmt: skip
    want = _reference_accelerations(pos, vel, pref, sources, seg, p)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def _reference_power_law(pos, vel, radius, agents, p: SocialForceParams) -> np.ndarray:
    """Karamouzas et al. (2014)'s force -dE/dtau grad_x tau of every robot, all pairs in numpy,
    with grad_x tau differentiated from tau = (-b - d) / a term by term (the kernel uses the
    simplified (x + v tau) / d)."""
    x = pos[:, None, :] - agents[None, :, :2]
    v = vel[:, None, :] - agents[None, :, 2:4]
    r_sum = radius[:, None] + agents[None, :, 4]
    a = (v * v).sum(-1)
    b = (x * v).sum(-1)
    c = (x * x).sum(-1) - r_sum**2
    disc = b * b - a * c
    use = (c > 0) & (b < 0) & (disc > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        d = np.sqrt(disc)
        tau = (-b - d) / a
        grad = -(v + (b[..., None] * v - a[..., None] * x) / d[..., None]) / a[..., None]
        de = p.ttc_k * (2 / tau + 1 / p.ttc_tau0) * np.exp(-tau / p.ttc_tau0) / tau**2
        f = de[..., None] * grad
    size = np.linalg.norm(f, axis=-1, keepdims=True)
    f = f * np.minimum(1.0, p.ttc_max_force / np.maximum(size, 1e-300))
    return np.where(use[..., None], f, 0.0).sum(1)


class _ReferenceSocialForce(PedestrianModel):
    """Social force through the all-pairs numpy reference (seeded noise drawn alike)."""

    def __init__(self) -> None:
        self.params = SocialForceParams()
        self._rng = np.random.default_rng(0)

    def reset(self, crowd: CrowdState, rng: np.random.Generator) -> None:
        self._rng = rng

    def drive(self, crowd: CrowdState, surroundings: Surroundings, clock: Clock) -> Drive:
        p = self.params
        pref = preferred_velocity(crowd)
        sources = np.concatenate(
            [np.concatenate([crowd.position, crowd.velocity], 1), surroundings.agents[:, :4]]
        )
        seg = surroundings.segments.reshape(-1, 4)
        acc = _reference_accelerations(crowd.position, crowd.velocity, pref, sources, seg, p)
        acc += _reference_power_law(
            crowd.position, crowd.velocity, crowd.radius, surroundings.agents, p
        )
        acc += p.fluctuation * self._rng.standard_normal(acc.shape)
        v = crowd.velocity + clock.dt * acc
        cap = p.vmax_factor * crowd.speed / np.maximum(np.linalg.norm(v, axis=1), 1e-12)
        return Drive.reactive(crowd, v * np.minimum(1.0, cap)[:, None])


def test_world_trajectories_match_the_reference_model() -> None:
    """Two dense crowds (in contact from the start) in a walled room with a robot: positions
    from the compiled kernel and from the all-pairs reference agree within 1e-9 m after 1.2 s.

    Rounding differences (fastmath, summation order) then grow about twofold per substep
    through the contacts, as between any two compilations of a chaotic many-body system: after
    3 s they reach centimetres, so longer horizons are not comparable bit for bit."""
    rng = np.random.default_rng(3)
    n = 40
    start = np.concatenate([rng.uniform([1, 1], [3, 7], (n // 2, 2)),
                            rng.uniform([5, 1], [7, 7], (n // 2, 2))])  # fmt: skip
    goal = start[::-1].copy()
    trajectories = []
    for model in (SocialForce(), _ReferenceSocialForce()):
        crowd = CrowdState.create(start, goal)
        world = World(crowd, model, Obstacles.box(0, 0, 8, 8), n_robots=1)
        world.reset(np.random.default_rng(0), robot_positions=np.array([[4.0, 0.5]]))
        out = []
        for _ in range(3):  # the robot walks north into them at 0.4 m/s (the power-law term)
            ticks = world.clock.tick + 1 + np.arange(world.config.substeps)
            y = 0.5 + 0.4 * ticks * world.config.substep
            path = np.stack([np.full_like(y, 4.0), y, 0 * y, 0.4 + 0 * y], 1)[:, None]
            world.step(path)
            out.append(world.crowd.position.copy())
        trajectories.append(np.array(out))
    fast, reference = trajectories
    assert np.abs(fast - reference).max() < 1e-9
    assert np.abs(fast[-1] - start).max() > 0.5  # they did walk
    assert world.contacts.ped_ped  # and touched
