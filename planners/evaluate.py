"""Evaluation of a planner against ETH/UCY ground truth (the seed paper's Sec. IV-A metrics).

Per window, K sampled paths are compared with the ground-truth future:

- ``ade`` / ``fde``: minADE_K and minFDE_K, each minimised separately over the K samples
  (the Social-GAN / CVM convention); ``mean_ade``: ADE averaged over all K samples.
- ``*_compliant``: the same against the envelope-compliant ground truth (the future projected
  onto the specs, planners/projection.py); ``compliance_cost_ade``: ADE of that projection
  against the raw ground truth (what compliance costs at best).
- ``velocity_/heading_violation_rate``: share of sampled paths with rho < 0 (exact
  robustness); ``*_violation_mean``: mean ReLU(-rho); ``gt_*_violation_rate``: the same share
  for the ground-truth futures.
- baselines on the same windows: CVM and CVM-S (K samples, Schoeller et al. 2020) and
  ``nostl_projected``: a no-STL model's samples projected onto the specs after the fact.

Example:
    >>> import planners
    >>> from planners.evaluate import evaluate
    >>> from planners.cvae import example_inputs
    >>> # see tests/planners/test_evaluate.py for a run on a synthetic scene
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np
import torch

from crowdsim.data import Windows
from planners.baselines import CVM_S_ANGLE_STD, ConstantVelocity
from planners.projection import project_paths
from planners.stl import LocomotionSpecs
from robot.limits import DEFAULT_LIMITS, LocomotionLimits

CHUNK = 2048  # windows per planner call (fixed: results do not depend on machine size)


class Planner(Protocol):
    def plan(self, observation: dict, samples: int = 1, seed: int | None = 0) -> np.ndarray: ...


@dataclass
class PathMetrics:
    """Per-window arrays of one planner's K samples (kept for plots)."""

    min_ade: np.ndarray  # (N,)
    min_fde: np.ndarray
    mean_ade: np.ndarray
    min_ade_compliant: np.ndarray
    min_fde_compliant: np.ndarray
    heading_violation: np.ndarray  # (N,) mean ReLU(-rho) over K
    velocity_violation: np.ndarray
    heading_violated: np.ndarray  # (N,) share of the K samples with rho < 0
    velocity_violated: np.ndarray

    def summary(self) -> dict[str, float]:
        return {
            "ade": _mean(self.min_ade),
            "fde": _mean(self.min_fde),
            "mean_ade": _mean(self.mean_ade),
            "ade_compliant": _mean(self.min_ade_compliant),
            "fde_compliant": _mean(self.min_fde_compliant),
            "velocity_violation_rate": _mean(self.velocity_violated),
            "heading_violation_rate": _mean(self.heading_violated),
            "velocity_violation_mean": _mean(self.velocity_violation),
            "heading_violation_mean": _mean(self.heading_violation),
        }


def _mean(x: np.ndarray) -> float:
    return float(np.mean(x)) if x.size else float("nan")


def sample_planner(
    planner: Planner,
    windows: Windows,
    samples: int,
    seed: int,
    progress: Callable[[int], None] | None = None,
) -> np.ndarray:
    """Paths (N, K, 8, 2) of ``planner`` on every window, in fixed chunks (seed + chunk)."""
    parts = []
    for i, lo in enumerate(range(0, len(windows), CHUNK)):
        obs = windows.subset(slice(lo, lo + CHUNK)).observation()
        parts.append(np.asarray(planner.plan(obs, samples=samples, seed=seed + i), np.float64))
        if progress is not None:
            progress(parts[-1].shape[0])
    if not parts:
        return np.zeros((0, samples, windows.future.shape[1], 2))
    return np.concatenate(parts)


def robustness(
    paths: np.ndarray, heading: np.ndarray, specs: LocomotionSpecs
) -> dict[str, np.ndarray]:
    """Exact rho of both specs for paths (N, K, 8, 2), headings (N,), computed in chunks."""
    n, k = paths.shape[:2]
    out = {"velocity": np.empty((n, k)), "heading": np.empty((n, k))}
    with torch.no_grad():
        for lo in range(0, n, CHUNK):
            p = torch.from_numpy(paths[lo : lo + CHUNK])
            h = torch.from_numpy(np.asarray(heading[lo : lo + CHUNK], np.float64))
            rho = specs.robustness(p, h[:, None].expand(p.shape[:2]))
            for key in out:
                out[key][lo : lo + CHUNK] = rho[key].numpy()
    return out


def path_metrics(
    paths: np.ndarray,
    future: np.ndarray,
    compliant: np.ndarray,
    heading: np.ndarray,
    specs: LocomotionSpecs,
) -> PathMetrics:
    err = np.linalg.norm(paths - future[:, None], axis=-1)  # (N, K, 8)
    err_c = np.linalg.norm(paths - compliant[:, None], axis=-1)
    rho = robustness(paths, heading, specs)
    return PathMetrics(
        min_ade=err.mean(-1).min(-1),
        min_fde=err[..., -1].min(-1),
        mean_ade=err.mean(-1).mean(-1),
        min_ade_compliant=err_c.mean(-1).min(-1),
        min_fde_compliant=err_c[..., -1].min(-1),
        heading_violation=np.maximum(-rho["heading"], 0).mean(-1),
        velocity_violation=np.maximum(-rho["velocity"], 0).mean(-1),
        heading_violated=(rho["heading"] < 0).mean(-1),
        velocity_violated=(rho["velocity"] < 0).mean(-1),
    )


@dataclass
class Evaluation:
    """The JSON-ready report and the per-window arrays behind it."""

    report: dict[str, Any]
    model: PathMetrics
    baselines: dict[str, PathMetrics]


def evaluate(
    planner: Planner,
    windows: Windows,
    samples: int = 20,
    seed: int = 0,
    nostl_planner: Planner | None = None,
    nostl_source: str | None = None,
    limits: LocomotionLimits = DEFAULT_LIMITS,
    progress: Callable[[int], None] | None = None,
) -> Evaluation:
    """All metrics of ``planner`` (K = ``samples``) and the baselines on ``windows``."""
    specs = LocomotionSpecs(limits, "exact")
    future = windows.future.astype(np.float64)
    heading = windows.heading.astype(np.float64)
    compliant = project_paths(future, heading, limits)
    gt_rho = robustness(future[:, None], heading, specs)
    cost = np.linalg.norm(compliant - future, axis=-1)

    def run(p: Planner, s: int, project: bool = False) -> PathMetrics:
        paths = sample_planner(p, windows, s, seed, progress)
        if project:
            paths = project_paths(paths, heading[:, None], limits)
        return path_metrics(paths, future, compliant, heading, specs)

    model = run(planner, samples)
    baselines = {
        "cvm": run(ConstantVelocity(0.0), 1),
        "cvm_s": run(ConstantVelocity(CVM_S_ANGLE_STD), samples),
    }
    if nostl_planner is not None:
        baselines["nostl_projected"] = run(nostl_planner, samples, project=True)
    report: dict[str, Any] = {
        **model.summary(),
        "compliance_cost_ade": _mean(cost.mean(-1)),
        "compliance_cost_fde": _mean(cost[:, -1]),
        "gt_velocity_violation_rate": _mean(gt_rho["velocity"][:, 0] < 0),
        "gt_heading_violation_rate": _mean(gt_rho["heading"][:, 0] < 0),
        "n_windows": len(windows),
        "samples": samples,
        "seed": seed,
        "limits": {k: v for k, v in limits.as_dict().items()},
        "baselines": {name: m.summary() for name, m in baselines.items()},
    }
    if "nostl_projected" in report["baselines"]:
        report["baselines"]["nostl_projected"]["source"] = nostl_source
    report["baselines"]["cvm"]["samples"] = 1
    report["baselines"]["cvm_s"]["samples"] = samples
    report["baselines"]["cvm_s"]["angle_std_deg"] = float(np.degrees(CVM_S_ANGLE_STD))
    return Evaluation(report, model, baselines)
