"""Bodies and brains from one genome: the evaluation of a population of different bodies.

A co-design genome is one real vector: the body genes of an encoding (`vsr_mj.bodies`: `direct`
or `cppn`, inside a grid), then the controller's genes. With `controller=nonsensing` there are
none: each voxel's rest side s0 + offset delta_s and phase come from the body's decoding. With
`controller=distributed` they are its one network's weights, the same for every body. So
Algorithm 1's mutation and bounds apply to the whole vector unchanged.

`CodesignProblem.evaluate` decodes a population, gives a body that is not viable
(`bodies.Body.viable`) the worst fitness without simulating it, groups the individuals that
share a body (`Body.key`) and simulates each group on one Batch of that body's robot; robots and
their evaluators are built once per distinct body and kept in a cache of the `cache` most
recently used. Fitness is the evaluator's: the CoM's displacement along +x (mm) in the
evolution scenario of a config of the even or uneven surface (a terrain is drawn for a body's
length: not yet for co-design).

Not yet: a CLI experiment, records (best.json with the body), render, report, export and the
Gymnasium env for evolved bodies (issue 25).
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Sequence

import numpy as np

from vsr_mj import bodies, config, controllers, environment, morphology
from vsr_mj.evaluator import WORST_FITNESS, Evaluator
from vsr_mj.robot import Robot

CONTROLLERS = ("nonsensing", "distributed")  # the controllers that fit any body


@dataclasses.dataclass
class Result:
    """What `CodesignProblem.evaluate` says of P genomes.

    Attributes:
        fitness_mm: (P,) distance along +x (mm); -inf where diverged or not viable.
        diverged: (P,) bool, the simulation failed; viable: (P,) bool, the body could be built.
        bodies: the P decoded bodies; built: how many robots this call built (cache misses).
    """

    fitness_mm: np.ndarray
    diverged: np.ndarray
    viable: np.ndarray
    bodies: list
    built: int


class CodesignProblem:
    """Evaluate co-design genomes (module docstring).

    Args:
        overrides: Hydra overrides of the world (physics, sim, env, controller; `morph` is unused).
        encoding: `direct` or `cppn` (`vsr_mj.bodies.ENCODINGS`); grid: its bounding grid, e.g.
            (5, 1, 4) or "5x1x4"; encoding_params: more arguments of the encoding (min_voxels, n_hidden).
        cache: robots (with their evaluators) kept between calls.
        capacity: the largest group of one body simulated at once.
        nthread: Batch threads.

    Raises:
        ConfigError: a bad override, grid, encoding or a controller that does not fit any body.
    """

    def __init__(
        self,
        overrides: Sequence[str] = (),
        *,
        encoding: str = "direct",
        grid=(5, 1, 4),
        encoding_params: dict | None = None,
        cache: int = 64,
        capacity: int = 32,
        nthread: int | None = 1,
    ):
        self.config = cfg = config.compose(list(overrides))
        checked = config.check_main(cfg)
        if cfg.controller.name not in CONTROLLERS:
            raise config.ConfigError(
                f"controller: {cfg.controller.name!r} does not fit any body; co-design takes one of {', '.join(CONTROLLERS)}"
            )
        if checked.terrain is not None or checked.terrains:
            raise config.ConfigError(f"env: {cfg.env.name!r} has a terrain; co-design runs on the even or uneven surface for now")
        for key, v in (("cache", cache), ("capacity", capacity)):
            if not config.is_integer(v) or v < 1:
                raise config.ConfigError(f"{key}: must be an integer >= 1, got {v!r}")
        self.encoding = bodies.encoding(encoding, grid, key="codesign", **(encoding_params or {}))
        self._checked, self._capacity, self._nthread, self._cache_size = checked, int(capacity), nthread, int(cache)
        self._cache: collections.OrderedDict[bytes, Evaluator] = collections.OrderedDict()
        self.n_body_genes = self.encoding.n_genes
        two = Robot(morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="probe"), checked.physics, checked.sim)
        self.control_period_s = two.control_period_s
        self._probe = self._controller(two.morph.voxels)  # the controller on any body: its genes, s0, delta_s
        self.n_controller_genes = 0 if cfg.controller.name == "nonsensing" else self._probe.n_params
        self.n_genes = self.n_body_genes + self.n_controller_genes
        lo, hi = self.encoding.bounds()
        if self.n_controller_genes:
            space = self._probe.search_space()
            lo, hi = np.concatenate([lo, space.lower]), np.concatenate([hi, space.upper])
        self.lower, self.upper = lo, hi
        self.n_sim = checked.sim.n_sim
        self.gravity = environment.scenario(checked.scenarios, cfg.env.evolution, self.n_sim, cfg.env.gravity_norm, {}, checked=True)

    def _controller(self, voxels: np.ndarray) -> controllers.Controller:
        return controllers.load(self.config.controller, len(voxels), self.control_period_s, voxels=voxels)

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """`size` random genomes: the encoding's draw, then the controller's."""
        body = self.encoding.random(rng, size)
        if not self.n_controller_genes:
            return body
        return np.concatenate([body, self._probe.random(rng, size)], axis=1)

    def evaluator_for(self, body: bodies.Body) -> Evaluator:
        """The (cached) evaluator of a viable body's robot."""
        ev = self._cache.get(body.key)
        if ev is not None:
            self._cache.move_to_end(body.key)
            return ev
        c = self._checked
        robot = Robot(body.morphology(), c.physics, c.sim, gravity=(0.0, 0.0, -float(self.config.env.gravity_norm)))
        ev = Evaluator(robot, self._controller(robot.morph.voxels), self._capacity, self._nthread)
        self._cache[body.key] = ev
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return ev

    def theta(self, body: bodies.Body, genome: np.ndarray) -> np.ndarray:
        """The controller parameters of one genome on its decoded body."""
        if self.n_controller_genes:
            return genome[self.n_body_genes :]
        s0, ds = self._probe.s0, self._probe.delta_s
        out = np.empty(2 * body.n)
        out[0::2], out[1::2] = s0 + body.offset * ds, body.phase
        return out

    def evaluate(self, genomes: np.ndarray) -> Result:
        """Decode, group by body, simulate each group on its robot's Batch (module docstring)."""
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        if genomes.shape[1] != self.n_genes:
            raise bodies.GenomeError(f"genomes: expected {self.n_genes} genes each, got shape {genomes.shape}")
        decoded = self.encoding.decode_all(genomes[:, : self.n_body_genes])
        P = len(genomes)
        fitness, diverged = np.full(P, WORST_FITNESS), np.zeros(P, dtype=bool)
        viable = np.array([b.viable for b in decoded], dtype=bool)
        groups: dict[bytes, list[int]] = {}
        for i, b in enumerate(decoded):
            if b.viable:
                groups.setdefault(b.key, []).append(i)
        misses = 0
        for ids in groups.values():
            body = decoded[ids[0]]
            misses += body.key not in self._cache
            ev = self.evaluator_for(body)
            theta = np.array([self.theta(decoded[i], genomes[i]) for i in ids])
            for start in range(0, len(ids), ev.capacity):
                part = ev.evaluate(theta[start : start + ev.capacity], self.gravity)
                sel = ids[start : start + ev.capacity]
                fitness[sel], diverged[sel] = part.fitness_mm, part.diverged
        return Result(fitness, diverged, viable, decoded, misses)
