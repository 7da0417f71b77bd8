"""Digit's locomotion specifications as STL formulas (the seed paper's Sec. II-C).

Signals of a planned path p_0 = 0, p_1..p_8 (metres, relative to the robot) and the robot's
current heading th_0:

- d_k = p_k - p_(k-1);  th_k = atan2(d_k), held at th_(k-1) when |d_k| < 1 mm
- v_sag,k, v_lat,k = d_k projected on the sagittal / lateral axes of th_(k-1), divided by T
- dth_k = wrap(th_k - th_(k-1))

Specifications (bounds from :data:`robot.limits.DEFAULT_LIMITS`, never hard-coded here):

- phi_sag = always(v_min <= v_sag <= v_max), phi_lat = always(|v_lat| <= v_lat_max)
- phi_vel = phi_sag and phi_lat;  phi_dth = always(|dth| < dth_max)
- with a region (``limits.is_region``): phi_lat = always(|v_lat| <= g(v_sag)) and
  phi_dth = always(|dth| < f(v_sag)), f and g the piecewise-linear bounds of the limits
  (``limits.dth_bound``, ``limits.v_lat_bound``, at most dth_max / v_lat_max)

Robustness comes from the stlcgpp library (Leung et al.; its formulas take one signal of
shape (time, ...), so batches go through :func:`torch.vmap`), either exact (min/max) or with
the log-sum-exp approximation of min/max at a temperature (smooth gradients).

Example:
    >>> import torch
    >>> path = torch.tensor([[[0.2 * k, 0.0] for k in range(1, 9)]])  # 0.5 m/s straight on
    >>> specs = LocomotionSpecs()
    >>> rho = specs.robustness(path, torch.zeros(1))
    >>> lim = DEFAULT_LIMITS  # the region: the lateral and turn bounds at 0.5 m/s
    >>> margins = (lim.v_sag_max - 0.5, 0.5 - lim.v_sag_min, float(lim.v_lat_limit(0.5)))
    >>> bool(abs(float(rho["velocity"][0]) - min(margins)) < 1e-5)  # the smallest margin
    True
    >>> bool(abs(float(rho["heading"][0]) - float(lim.dth_limit(0.5))) < 1e-5)  # f(0.5) - 0
    True
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from stlcgpp.formula import Always, Predicate

from planners import stl_array
from robot.limits import DEFAULT_LIMITS, LocomotionLimits, SpeedBound

MIN_STEP = 1e-3  # m: a displacement shorter than this carries no heading (held)
ROBUSTNESS_METHODS = ("exact", "logsumexp")


class _TorchOps:
    """The array operations of :func:`path_signals` and :func:`path_margins` on tensors."""

    atan2, sin, cos = torch.atan2, torch.sin, torch.cos
    minimum, full_like, where = torch.minimum, torch.full_like, torch.where

    @staticmethod
    def step_of(path: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """d_k = p_k - p_(k-1) (p_0 = 0) and |d_k|."""
        d = torch.diff(path, dim=-2, prepend=torch.zeros_like(path[..., :1, :]))
        return d, torch.linalg.vector_norm(d, dim=-1)

    @staticmethod
    def last_moving(moving: torch.Tensor) -> torch.Tensor:
        """Per step, the index of the last moving step up to it (-1 before any)."""
        steps = torch.arange(moving.shape[-1], device=moving.device).expand_as(moving)
        return torch.where(moving, steps, torch.full_like(steps, -1)).cummax(-1).values

    @staticmethod
    def prepend(first: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
        """[first, x_0, x_1, ...] along the last axis, ``first`` (...) one per row."""
        return torch.cat([first.to(x.dtype).expand(x.shape[:-1])[..., None], x], -1)

    @staticmethod
    def gather(x: torch.Tensor, index: torch.Tensor) -> torch.Tensor:
        return torch.gather(x, -1, index)

    @staticmethod
    def clip(x: torch.Tensor, lo: float, hi: float) -> torch.Tensor:
        return torch.clamp(x, lo, hi)

    @staticmethod
    def amin(x: torch.Tensor) -> torch.Tensor:
        return x.amin(-1)


def _through_torch(fn):  # noqa: ANN001, ANN202 - a torch elementwise function
    return lambda *xs: fn(*(torch.from_numpy(x) for x in xs)).numpy()


_STEPS = np.arange(64)  # waypoint indices (paths have 8)


class _NumpyOps:
    """The same operations on NumPy arrays, with torch's own transcendental functions and
    norm on arrays of the same shape, strides and order as the tensor path has them (torch's
    kernels round differently on strided or differently sized input), so both give the same
    bits; the rest is IEEE arithmetic, the same operations in the same order."""

    atan2, sin = _through_torch(torch.atan2), _through_torch(torch.sin)
    cos = _through_torch(torch.cos)
    minimum, full_like, where = np.minimum, np.full_like, np.where

    @staticmethod
    def step_of(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = path.copy()
        np.subtract(path[..., 1:, :], path[..., :-1, :], out=d[..., 1:, :])
        return d, torch.linalg.vector_norm(torch.from_numpy(d), dim=-1).numpy()

    @staticmethod
    def last_moving(moving: np.ndarray) -> np.ndarray:
        return np.maximum.accumulate(np.where(moving, _STEPS[: moving.shape[-1]], -1), axis=-1)

    @staticmethod
    def prepend(first: np.ndarray, x: np.ndarray) -> np.ndarray:
        out = np.empty((*x.shape[:-1], x.shape[-1] + 1), x.dtype)
        out[..., 0] = first
        out[..., 1:] = x
        return out

    @staticmethod
    def gather(x: np.ndarray, index: np.ndarray) -> np.ndarray:
        rows = x.reshape(-1, x.shape[-1])
        flat = index.reshape(-1, index.shape[-1])
        return rows[np.arange(rows.shape[0])[:, None], flat].reshape(index.shape)

    @staticmethod
    def clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
        return np.minimum(np.maximum(x, lo), hi)  # torch.clamp's min(max(x, lo), hi)

    @staticmethod
    def amin(x: np.ndarray) -> np.ndarray:
        return x.min(-1)


def _ops(x: torch.Tensor | np.ndarray) -> type[_TorchOps] | type[_NumpyOps]:
    return _TorchOps if isinstance(x, torch.Tensor) else _NumpyOps


@dataclass(frozen=True)
class PathSignals:
    """STL signals of a batch of paths, each (..., 8) (tensors, or arrays for arrays)."""

    v_sag: torch.Tensor  # m/s along the previous heading
    v_lat: torch.Tensor  # m/s across the previous heading (left positive)
    dth: torch.Tensor  # rad, heading change per step, wrapped
    heading: torch.Tensor  # rad, th_1..th_8


def path_signals(path: torch.Tensor, heading0: torch.Tensor, step_time: float) -> PathSignals:
    """Signals of paths ``path`` (..., 8, 2) starting at 0 with heading ``heading0`` (...);
    tensors (differentiable) or NumPy arrays (the same bits).

    Vectorised over the steps: a step's heading is that of the last moving step up to it
    (``heading0`` before any), gathered by a running maximum of moving-step indices; the
    same values and gradients as stepping through the path one waypoint at a time."""
    xp = _ops(path)
    d, step = xp.step_of(path)
    moving = step >= MIN_STEP
    # atan2 of a (near) zero vector has an unbounded gradient: feed a safe dummy there
    safe = xp.where(moving[..., None], d, xp.full_like(d, 1.0))
    raw = xp.atan2(safe[..., 1], safe[..., 0])
    heading = xp.gather(xp.prepend(heading0, raw), xp.last_moving(moving) + 1)
    prev_heading = xp.prepend(heading0, heading[..., :-1])
    c, s = xp.cos(prev_heading), xp.sin(prev_heading)
    turn = heading - prev_heading
    return PathSignals(
        v_sag=(d[..., 0] * c + d[..., 1] * s) / step_time,
        v_lat=(-d[..., 0] * s + d[..., 1] * c) / step_time,
        dth=xp.atan2(xp.sin(turn), xp.cos(turn)),  # robot.lip.wrap_angle's, differentiable
        heading=heading,
    )


def shrunk_limits(limits: LocomotionLimits, fraction: float) -> LocomotionLimits:
    """``limits`` with every bound of the specifications moved inwards by ``fraction`` of
    itself: v_sag in [(1-F) v_min, (1-F) v_max], |v_lat| <= (1-F) g(v), |dth| < (1-F) f(v).

    A hinge margin relative to each bound (``TrainConfig.stl_margin_per_bound``): a margin of
    F x v_max on phi_vel's robustness would ask more than the whole of a region's lateral
    bound where it is small (REGION: g = 0.075 m/s above 1 m/s, 5% of v_max = 0.0575 m/s).

        >>> from robot.limits import REGION
        >>> s = shrunk_limits(REGION, 0.05)
        >>> round(s.v_sag_max, 4), round(float(s.v_lat_limit(1.05)), 5)
        (1.0925, 0.07125)
    """
    keep = 1.0 - float(fraction)

    def scaled(bound: SpeedBound | None) -> SpeedBound | None:
        if bound is None:
            return None
        return SpeedBound(bound.speeds, tuple(keep * b for b in bound.values))

    return limits.with_updates(
        v_sag_min=keep * limits.v_sag_min,
        v_sag_max=keep * limits.v_sag_max,
        v_lat_max=keep * limits.v_lat_max,
        dth_max=keep * limits.dth_max,
        dth_bound=scaled(limits.dth_bound),
        v_lat_bound=scaled(limits.v_lat_bound),
    )


def _component(index: int, name: str) -> Predicate:
    return Predicate(name, lambda s: s[..., index])


def speed_bound(bound: SpeedBound, v: torch.Tensor) -> torch.Tensor:
    """b(v) of a piecewise-linear SpeedBound (np.interp's values, differentiable for
    tensors; arrays give arrays)."""
    xp = _ops(v)
    if xp is _NumpyOps:
        return _speed_bound_array(bound, v)
    out = xp.full_like(v, bound.values[0])
    for i in range(len(bound.speeds) - 1):
        v0, v1 = bound.speeds[i], bound.speeds[i + 1]
        slope = (bound.values[i + 1] - bound.values[i]) / (v1 - v0)
        out = out + slope * (xp.clip(v, v0, v1) - v0)
    return out


def _speed_bound_array(bound: SpeedBound, v: np.ndarray) -> np.ndarray:
    """speed_bound's loop for arrays in a few calls, the same bits: every segment's term
    slope * (clip(v, v0, v1) - v0) at once, then summed onto b(v_0) one segment after the
    other (np.add.accumulate adds in order, as the loop does)."""
    v0, v1, slope = stl_array.bound_segments(bound, v.dtype)
    terms = np.empty((*v.shape, v0.size + 1), v.dtype)
    terms[..., 0] = bound.values[0]
    np.multiply(slope, np.minimum(np.maximum(v[..., None], v0), v1) - v0, out=terms[..., 1:])
    return np.add.accumulate(terms, axis=-1)[..., -1]


def _limit(bound: SpeedBound | None, cap: float, v: torch.Tensor) -> torch.Tensor:
    xp = _ops(v)
    limit = xp.full_like(v, cap)
    return limit if bound is None else xp.minimum(limit, speed_bound(bound, v))


def _region(
    bound: SpeedBound | None, cap: float, name: str, x: int, v: int, strict: bool
) -> Predicate:
    """+-x <= min(cap, b(v)) (``<`` if strict) on a signal whose components x, v are the
    bounded quantity and the sagittal speed."""
    upper = Predicate(name, lambda s: s[..., x] - _limit(bound, cap, s[..., v]))
    lower = Predicate(f"-{name}", lambda s: -s[..., x] - _limit(bound, cap, s[..., v]))
    return (upper < 0.0) & (lower < 0.0) if strict else (upper <= 0.0) & (lower <= 0.0)


def _region_margin(
    bound: SpeedBound | None, cap: float, x: torch.Tensor, v: torch.Tensor
) -> torch.Tensor:
    """min(cap, b(v)) -+ x: the closed form of :func:`_region`'s robustness, per step."""
    limit = _limit(bound, cap, v)
    return _ops(x).minimum(limit - x, limit + x)


def path_margins(
    path: torch.Tensor, heading0: torch.Tensor, limits: LocomotionLimits = DEFAULT_LIMITS
) -> dict[str, torch.Tensor]:
    """Exact robustness of phi_vel ("velocity") and phi_dth ("heading") in closed form (min
    over steps of the bound margins) of paths (..., 8, 2) heading ``heading0`` (...) now.

    Equal to :meth:`LocomotionSpecs.robustness` with ``method="exact"`` (tested), without
    stlcgpp's per-formula graph: for tensors (best-of-K selection at run time) and for NumPy
    arrays (the env's STL term, a tenth of the time for a few paths), with the same bits.

        >>> import numpy as np
        >>> straight = np.array([[[0.2 * k, 0.0] for k in range(1, 9)]])  # 0.5 m/s on
        >>> rho = path_margins(straight, np.zeros(1))
        >>> bool(rho["velocity"][0] > 0), bool(rho["heading"][0] > 0)
        (True, True)
    """
    if type(path) is np.ndarray and stl_array.usable(path, heading0):  # the env's: one batch
        return stl_array.margins(path, heading0, limits)
    lim = limits
    sig = path_signals(path, heading0, lim.step_time)
    xp = _ops(path)
    sag = xp.minimum(lim.v_sag_max - sig.v_sag, sig.v_sag - lim.v_sag_min)
    if lim.is_region:
        lat = _region_margin(lim.v_lat_bound, lim.v_lat_max, sig.v_lat, sig.v_sag)
        head = _region_margin(lim.dth_bound, lim.dth_max, sig.dth, sig.v_sag)
    else:
        lat = xp.minimum(lim.v_lat_max - sig.v_lat, sig.v_lat + lim.v_lat_max)
        head = lim.dth_max - abs(sig.dth)
    vel = xp.minimum(sag, lat)
    return {"velocity": xp.amin(vel), "heading": xp.amin(head)}


class LocomotionSpecs:
    """phi_vel and phi_dth for one envelope, evaluated with stlcgpp over a batch."""

    def __init__(
        self,
        limits: LocomotionLimits = DEFAULT_LIMITS,
        method: str = "exact",
        temperature: float = 20.0,
    ) -> None:
        if method not in ROBUSTNESS_METHODS:
            raise ValueError(f"robustness method {method!r}; allowed: {ROBUSTNESS_METHODS}")
        self.limits = limits
        self.method = method
        self.temperature = float(temperature)
        sag, lat = _component(0, "v_sag"), _component(1, "v_lat")
        dth = _component(0, "dth")
        self.phi_sag = Always((sag <= limits.v_sag_max) & (sag >= limits.v_sag_min))
        if limits.is_region:
            # |x| <= b(v_sag), the region's piecewise-linear bounds (robot/limits.py); the
            # heading signal carries v_sag as its second component.
            self.phi_lat = Always(
                _region(limits.v_lat_bound, limits.v_lat_max, "v_lat", 1, 0, strict=False)
            )
            self.phi_dth = Always(
                _region(limits.dth_bound, limits.dth_max, "dth", 0, 1, strict=True)
            )
        else:
            self.phi_lat = Always((lat <= limits.v_lat_max) & (lat >= -limits.v_lat_max))
            self.phi_dth = Always((dth < limits.dth_max) & (dth > -limits.dth_max))
        self.phi_vel = self.phi_sag & self.phi_lat
        kwargs = (
            {"approx_method": "true"}
            if method == "exact"
            else {"approx_method": "logsumexp", "temperature": self.temperature}
        )
        self._vel = torch.vmap(lambda s: self.phi_vel.robustness(s, **kwargs))
        self._dth = torch.vmap(lambda s: self.phi_dth.robustness(s, **kwargs))

    def signals(self, path: torch.Tensor, heading0: torch.Tensor) -> PathSignals:
        return path_signals(path, heading0, self.limits.step_time)

    def robustness(self, path: torch.Tensor, heading0: torch.Tensor) -> dict[str, torch.Tensor]:
        """rho of phi_vel ("velocity") and phi_dth ("heading") for paths (..., 8, 2)."""
        sig = self.signals(path, heading0)
        lead = path.shape[:-2]
        # stlcgpp builds its masks in float32: evaluate in float32 (signals keep the input dtype)
        vel_signal = torch.stack([sig.v_sag, sig.v_lat], -1).reshape(-1, path.shape[-2], 2).float()
        if self.limits.is_region:
            dth_signal = torch.stack([sig.dth, sig.v_sag], -1).reshape(-1, path.shape[-2], 2)
            dth_signal = dth_signal.float()
        else:
            dth_signal = sig.dth.reshape(-1, path.shape[-2], 1).float()
        if vel_signal.shape[0] == 0:
            empty = path.new_zeros(lead)
            return {"velocity": empty, "heading": empty.clone()}
        return {
            "velocity": self._vel(vel_signal).reshape(lead),
            "heading": self._dth(dth_signal).reshape(lead),
        }

    def margins(self, path: torch.Tensor, heading0: torch.Tensor) -> dict[str, torch.Tensor]:
        """:func:`path_margins` of this envelope: the exact robustness in closed form."""
        return path_margins(path, heading0, self.limits)

    def losses(self, path: torch.Tensor, heading0: torch.Tensor) -> dict[str, torch.Tensor]:
        """Per-path losses ReLU(-rho) of both specifications (the paper's Eqs. 1-2)."""
        rho = self.robustness(path, heading0)
        return {key: torch.relu(-value) for key, value in rho.items()}
