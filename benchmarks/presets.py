"""What a sim preset does to closed-loop results: evolved bests replayed at every preset.

    python -m benchmarks.presets RUN_DIR... [--sim paper fast coarse]

For each finished run folder (best.json), the best individual is evaluated at each preset of
--sim (the run's own config otherwise: morph, physics, controller, env's evolution scenario) and
its distance printed next to the fitness the run recorded. A controller evolved at a coarse
preset that keeps its distance at `sim=paper` found a gait of the robot; one that loses it found
a gait of the timestep. Then a summary per (preset evolved at, controller): the mean fitness at
its own preset, and the mean distance of the same bests replayed at each preset.
"""

from __future__ import annotations

import argparse
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np
from omegaconf import OmegaConf

from vsr_mj.config import MainConfig, compose
from vsr_mj.evaluation.build import build
from vsr_mj.system import records


def replay_at(run_dir: Path, sim: str) -> tuple[dict, float]:
    """(the run's recorded config, its best's distance in mm at preset `sim`)."""
    best = records.Best.read(run_dir / records.BEST)
    cfg = OmegaConf.merge(OmegaConf.structured(MainConfig), best.config)
    preset = compose([f"sim={sim}"]).sim
    cfg.sim = OmegaConf.merge(preset, {"nthread": 1})
    parts = build(cfg, 1, 1)
    ev = parts.evaluator.evaluate(np.array([best.theta]), parts.gravity[parts.evolution])
    return best.config, float(ev.fitness_mm[0])


def preset_of(config: dict) -> str:
    """The conf/sim preset a recorded sim config equals (or 'custom')."""
    for name in ("paper", "fast", "coarse"):
        p = OmegaConf.to_container(compose([f"sim={name}"]).sim)
        if all(config["sim"].get(k) == v for k, v in p.items() if k != "nthread"):
            return name
    return "custom"


def main(argv=None) -> list[dict]:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="run folders (with best.json)")
    ap.add_argument("--sim", nargs="+", default=["paper", "fast", "coarse"], help="presets to replay at")
    args = ap.parse_args(argv)
    print("| run | evolved at | controller | fitness (mm) | " + " | ".join(f"at {s}" for s in args.sim) + " |")
    print("|---|---|---|---|" + "---|" * len(args.sim))
    rows = []
    for run in args.runs:
        result = records.Result.read(run / records.RESULT)
        dist = {}
        for s in args.sim:
            config, dist[s] = replay_at(run, s)
        row = {
            "run": str(run),
            "evolved": preset_of(config),
            "controller": config["controller"]["name"],
            "fitness": result.fitness_mm,
            **dist,
        }
        rows.append(row)
        cells = " | ".join(f"{dist[s]:.1f}" for s in args.sim)
        print(f"| {run} | {row['evolved']} | {row['controller']} | {row['fitness']:.1f} | {cells} |", flush=True)
    print()
    print("| evolved at | controller | runs | mean fitness (mm) | " + " | ".join(f"mean at {s}" for s in args.sim) + " |")
    print("|---|---|---|---|" + "---|" * len(args.sim))
    groups = defaultdict(list)
    for r in rows:
        groups[(r["evolved"], r["controller"])].append(r)
    for (evolved, ctrl), rs in sorted(groups.items()):
        means = " | ".join(f"{np.mean([r[s] for r in rs]):.1f}" for s in args.sim)
        print(f"| {evolved} | {ctrl} | {len(rs)} | {np.mean([r['fitness'] for r in rs]):.1f} | {means} |")
    return rows


if __name__ == "__main__":
    main()
    sys.exit(0)
