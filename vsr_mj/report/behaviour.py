"""Behaviour maps (the paper's Figures 5 and 6): CoM-trajectory descriptors, their MDS embedding and spread."""

from __future__ import annotations

import dataclasses
import inspect
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from vsr_mj.report.runs import CONTROLLERS, MORPHS, kept_and_diverged, order


def descriptor(com: np.ndarray) -> np.ndarray:
    """|DFT| of the CoM's x and of its z over the n_sim steps, concatenated: (2 n_sim,).

    Args:
        com: (n_sim + 1, 3) (the initial position first, which is dropped) or (n_sim, 3).
    """
    com = np.asarray(com, dtype=np.float64)
    x, z = com[1:, 0], com[1:, 2]
    return np.concatenate([np.abs(np.fft.fft(x)), np.abs(np.fft.fft(z))])


def embed(descriptors: np.ndarray, seed: int = 0) -> np.ndarray:
    """Metric MDS of (N, D) descriptors to (N, 2), deterministic for a seed."""
    from sklearn.manifold import MDS  # lazy: scikit-learn costs ~1 s to import and only embeddings need it

    d = np.asarray(descriptors, dtype=np.float64)
    if len(d) <= 1:
        return np.zeros((len(d), 2))
    params = inspect.signature(MDS).parameters
    kw: dict[str, Any] = dict(n_components=2, random_state=seed, n_init=4, max_iter=300)
    if "metric_mds" in params:  # scikit-learn >= 1.8 names metric MDS so
        kw.update(metric_mds=True, init="random")
    else:
        kw.update(metric=True)
    return MDS(**kw).fit_transform(d)


def spread(descriptors: np.ndarray, labels: Sequence[str] | np.ndarray) -> dict:
    """Mean pairwise distance within each label's cloud, and the distance between cloud centres.

    Args:
        descriptors: (N, D). labels: N controller names.

    Returns:
        {`<label>_within`: mean distance (nan below 2 points), `<label>_n`: points, `between_centres`: the
        distance between the first two labels' centres (nan with fewer)}, behaviour.csv's columns.
    """
    d = np.asarray(descriptors, dtype=np.float64)
    labels = np.asarray(labels)
    out = {}
    centres = {}
    for lab in order(set(labels.tolist()), CONTROLLERS):
        pts = d[labels == lab]
        if len(pts) > 1:
            diff = pts[:, None, :] - pts[None, :, :]
            dist = np.sqrt((diff**2).sum(-1))
            out[f"{lab}_within"] = float(dist[np.triu_indices(len(pts), 1)].mean())
        else:
            out[f"{lab}_within"] = math.nan
        out[f"{lab}_n"] = int(len(pts))
        centres[lab] = pts.mean(axis=0)
    labs = list(centres)
    out["between_centres"] = float(np.linalg.norm(centres[labs[0]] - centres[labs[1]])) if len(labs) >= 2 else math.nan
    return out


@dataclasses.dataclass
class Panel:
    """One behaviour map panel: a morphology's best controllers in one measure.

    Attributes:
        morph, scenario: the panel's morphology and the scenario of its trajectories.
        measure: "fitness" (the evolution scenario) or a validation scenario.
        diverged: controller -> runs left out as diverged, in column order (every controller of the row).
        labels: the controller of each point; xy: (len(labels), 2) their MDS embedding.
        spread: `spread`'s statistics and `<controller>_diverged`: the panel's behaviour.csv columns.
    """

    morph: str
    scenario: str
    measure: str
    diverged: dict
    labels: list
    xy: np.ndarray
    spread: dict


def behaviour_panels(runs: list, env: str, measures_of) -> list[Panel]:
    """Per (morph, measure) panel, measure "fitness" (the evolution scenario's trajectory) or a validation
    scenario: the runs kept in the measure (`kept_and_diverged`, so those of its table cell) that have its
    trajectory, descriptors, MDS, spread, and per controller the runs left out as diverged.

    Args:
        runs: the group's runs; env: the environment whose runs are mapped.
        measures_of: the env's runs -> the measures to map, in panel order.
    """
    sel = [r for r in runs if r.env == env]
    panels = []
    for morph in order({r.morph for r in sel}, MORPHS):
        mine = [r for r in sel if r.morph == morph]
        for m in measures_of(sel):
            key: Callable[..., str] = (lambda r: f"com_{r.evolution}") if m == "fitness" else (lambda r, m=m: f"com_{m}")
            if not any(key(r) in r.trajectories for r in mine):
                continue
            ctrls = order({r.controller for r in mine}, CONTROLLERS)
            kept, div = kept_and_diverged(mine, m)
            group = [r for r in kept if key(r) in r.trajectories]
            if group:
                lengths = [len(r.trajectories[key(r)]) for r in group]
                n = max(set(lengths), key=lengths.count)
                group = [r for r in group if len(r.trajectories[key(r)]) == n]
            desc = np.stack([descriptor(r.trajectories[key(r)]) for r in group]) if group else np.zeros((0, 0))
            labels = [r.controller for r in group]
            diverged = {c: sum(r.controller == c for r in div) for c in ctrls}
            sp = {f"{c}_{k}": v for c in ctrls for k, v in (("within", math.nan), ("n", 0))} | spread(desc, labels)
            sp |= {f"{c}_diverged": k for c, k in diverged.items()}
            scenario = mine[0].evolution if m == "fitness" else m
            panels.append(Panel(morph, scenario, m, diverged, labels, embed(desc), sp))
    return panels
