"""Bodies and brains from one genome: the evaluation of a population of different bodies.

A co-design genome is one real vector: the body genes of an encoding (`vsr_mj.body.bodies`: `direct`
or `cppn`, inside a grid), then the controller's genes. With `controller=nonsensing` there are
none: each voxel's rest side s0 + offset delta_s and phase come from the body's decoding. With
`controller=distributed` they are its one network's weights, the same for every body. So
Algorithm 1's mutation and bounds apply to the whole vector unchanged.

`CodesignProblem.evaluate` decodes a population, gives a body that is not viable
(`bodies.Body.viable`) the worst fitness without simulating it, builds a robot once per distinct
body (`Body.key`; a cache keeps the `cache` most recently used), and simulates all the bodies of
one voxel count together, on one Batch: robots of n voxels share MuJoCo's data layout, so each
simulation runs its own body's model and tables (`vsr_mj.physics.group`), and each individual gets what
it would get alone on its body's robot, bit for bit. So a generation costs one Batch per voxel
count present, not one per body (`benchmarks.codesign`); `grouped=False` gives the latter.
Fitness is the evaluator's: the CoM's displacement along +x (mm) in the evolution scenario of
a config of the even or uneven surface (a terrain is drawn for a body's length: not for
co-design).

A run co-designs when its `morph` has an `encoding` (conf/morph/direct.yaml, cppn.yaml;
`python -m vsr_mj.main morph=direct controller=nonsensing`, `experiment=codesign`): the problem
is then the EA's search space (`n_params`, `bounds`, `random`, `search_space`), and the run's
best is written as a fixed body (`fixed_config`) with its controller's parameters, so that
best.json replays, renders, exports and makes a Gymnasium env like any run's.
"""

from __future__ import annotations

import collections
import dataclasses
from collections.abc import Sequence
from typing import cast

import numpy as np
from omegaconf import OmegaConf

from vsr_mj import config, controllers
from vsr_mj.body import bodies, morphology
from vsr_mj.body.robot import Robot
from vsr_mj.controllers import InvalidParameters, SearchSpace
from vsr_mj.evaluation.build import build
from vsr_mj.evaluation.evaluator import WORST_FITNESS, Evaluator
from vsr_mj.physics import environment
from vsr_mj.physics.group import BodyGroup
from vsr_mj.system import cores


def is_codesign(cfg) -> bool:
    """Whether a config's body is evolved (its `morph` has an `encoding`)."""
    return cfg.morph.get("encoding") is not None


def encoding_of(morph, *, key: str = "morph") -> bodies.Encoding:
    """The encoding a `morph` node with `encoding` names, on its `grid` (default 5x1x4); its keys
    are those `config.check_codesign` checks.

    Raises:
        ConfigError: naming `morph.<key>` of a bad encoding, grid, min_voxels or n_hidden.
    """
    params = {"min_voxels": morph.get("min_voxels", 2)}
    if morph.get("n_hidden") is not None:
        params["n_hidden"] = morph.get("n_hidden")
    grid = morph.get("grid")
    return bodies.encoding(morph.get("encoding"), config.DEFAULT_GRID if grid is None else list(grid), key=key, **params)


def fixed_config(cfg, voxels, name: str | None = None):
    """`cfg` with its evolved body replaced by the fixed one of `voxels` ((n, 3) cells, e.g.
    `Body.voxels`, or a runs table's `body` column): what best.json records.

    The result builds with `vsr_mj.evaluation.build.build` like any morphology of one's own (the
    morphology keeps the run's `morph.name`).
    """
    d = cast(dict, OmegaConf.to_container(cfg, resolve=True))  # a DictConfig's container is a dict
    d["morph"] = {"name": name or cfg.morph.name, "voxels": np.asarray(voxels, dtype=np.int64).tolist()}
    return OmegaConf.merge(OmegaConf.structured(config.MainConfig), d)


@dataclasses.dataclass
class CodesignResult:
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
        overrides: Hydra overrides of the world (physics, sim, env, controller, and `morph=direct`
            or `morph=cppn` with its keys for the body's encoding).
        cfg: a composed (or checked) config instead of `overrides`: a run's.
        encoding: `direct` or `cppn` (`vsr_mj.config.ENCODINGS`); grid: its bounding grid, e.g.
            (5, 1, 4) or "5x1x4"; encoding_params: more arguments of the encoding (min_voxels,
            n_hidden). Given any of them, they are the encoding (default direct on 5x1x4);
            given none, the config's `morph` is, where it has an `encoding`.
        cache: robots kept between calls.
        capacity: the most individuals simulated at once on one Batch (of one voxel count, or
            with `grouped=False` of one body); each Batch is made for the individuals it runs.
        nthread: Batch threads.
        grouped: simulate the bodies of one voxel count on one Batch (the default), or each
            distinct body on its own (what the throughput benchmark compares it with).

    Raises:
        ConfigError: a bad override, grid, encoding or a controller that does not fit any body.
    """

    nominal = True  # `fitness` is the distance the record holds

    def __init__(
        self,
        overrides: Sequence[str] = (),
        *,
        cfg=None,
        encoding: str | None = None,
        grid=None,
        encoding_params: dict | None = None,
        cache: int = 64,
        capacity: int = 32,
        nthread: int | None = 1,
        grouped: bool = True,
    ):
        config.check_arguments(overrides, nthread, cache=(cache, 100_000), capacity=(capacity, 1_000_000))
        checked = config.check_main(cfg if cfg is not None else config.compose(list(overrides)))
        self.config = cfg = checked.cfg
        if cfg.controller.name not in config.FITS_ANY_BODY:
            raise config.ConfigError(
                f"controller: {cfg.controller.name!r} does not fit any body; co-design takes one of {', '.join(config.FITS_ANY_BODY)}"
            )
        if checked.terrain is not None or checked.terrains:
            raise config.ConfigError(f"env: {cfg.env.name!r} has a terrain; an evolved body runs on the even or uneven surface")
        if encoding is None and grid is None and encoding_params is None and is_codesign(cfg):
            self.encoding = encoding_of(cfg.morph)  # the run's: morph.encoding, grid, min_voxels, n_hidden
        else:
            grid = config.DEFAULT_GRID if grid is None else grid
            self.encoding = bodies.encoding(encoding or "direct", grid, key="codesign", **(encoding_params or {}))
        self._checked, self._capacity, self._cache_size = checked, int(capacity), int(cache)
        self.nthread = nthread or checked.sim.nthread or cores.usable_cores()  # as `Evaluator` resolves it
        self._cache: collections.OrderedDict[bytes, Robot] = collections.OrderedDict()
        self.grouped = bool(grouped)
        self.n_body_genes = self.encoding.n_genes
        two = Robot(morphology.from_voxels([[0, 0, 0], [1, 0, 0]], name="probe"), checked.physics, checked.sim)
        self.control_period_s = two.control_period_s
        self._probe = self._controller(two.morph.voxels)  # the controller on any body: its genes, s0, delta_s
        self.n_controller_genes = 0 if cfg.controller.name == "nonsensing" else self._probe.n_params
        self.n_genes = self.n_body_genes + self.n_controller_genes
        # Before anything is allocated: a Batch at the grid's worst body, the cached robots, the genomes.
        n = self.encoding.grid.n_cells
        need = (self._capacity + self._cache_size) * 8 * 16 * (7 + 6 + 1) * n + 4 * 8 * self._capacity * self.n_genes
        what = f"{self._capacity} simulations and {self._cache_size} cached robots of up to {n} voxels ({self.encoding.grid.nx}x{self.encoding.grid.ny}x{self.encoding.grid.nz})"
        cores.check_memory(need, what, "use a smaller morph.grid or ea.n_pop")
        lo, hi = self.encoding.bounds()
        scale, periodic = (hi - lo) / 2.0, self.encoding.periodic()
        if self.n_controller_genes:
            space = self._probe.search_space()
            lo, hi = np.concatenate([lo, space.lower]), np.concatenate([hi, space.upper])
            scale, periodic = np.concatenate([scale, space.scale]), np.concatenate([periodic, space.periodic])
        self.lower, self.upper = lo, hi
        self._space = SearchSpace(lo, hi, scale, periodic)
        self.n_sim = checked.sim.n_sim
        self._check_reachable()
        self.gravity = environment.scenario(checked.scenarios, cfg.env.evolution, self.n_sim, cfg.env.gravity_norm, {}, checked=True)

    PROBE_BODIES = 256  # random genomes decoded (not simulated) before a run: can it make a viable body at all?

    def _check_reachable(self) -> None:
        """Refuse an encoding whose random bodies are never viable (e.g. morph.min_voxels near the grid's
        cells): the run would spend its whole budget on none. Decodes PROBE_BODIES genomes of a fixed seed."""
        lo, hi = self.encoding.bounds()
        genes = np.random.default_rng(0).uniform(lo, hi, size=(self.PROBE_BODIES, len(lo)))
        if any(b.viable for b in self.encoding.decode_all(genes)):
            return
        g = self.encoding.grid
        raise config.ConfigError(
            f"morph.min_voxels: none of {self.PROBE_BODIES} random bodies in the {g.nx}x{g.ny}x{g.nz} grid has "
            f"{self.encoding.min_voxels} connected voxels or more, so evolution would have nothing to select; "
            "lower morph.min_voxels or enlarge morph.grid"
        )

    # ------------------------------------------------ the EA's search space (a controller's interface)
    @property
    def n_params(self) -> int:
        """|genome|: body genes, then controller genes."""
        return self.n_genes

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The finite box AFPO clips mutants to: the encoding's, then the controller's search box."""
        return self.lower, self.upper

    def search_space(self) -> SearchSpace:
        """The box of `bounds`, a scale per gene (half a body gene's range; the controller's scale), the phases periodic."""
        return self._space

    def describe(self) -> str:
        """A one-line summary for logs."""
        g = self.encoding.grid
        return (
            f"{self.encoding.name} bodies in a {g.nx}x{g.ny}x{g.nz} grid with a {self.config.controller.name} controller, "
            f"|genome| = {self.n_genes} ({self.n_body_genes} body + {self.n_controller_genes} controller genes)"
        )

    def check(self, genomes: np.ndarray) -> np.ndarray:
        """`genomes` as a float (P, n_genes) array, or InvalidParameters naming what is wrong."""
        g = np.asarray(genomes, dtype=np.float64)
        if g.ndim != 2 or g.shape[1] != self.n_genes:
            raise InvalidParameters(f"co-design: expected genomes of shape (P, {self.n_genes}), got {g.shape}")
        bad = np.argwhere(~np.isfinite(g))
        if len(bad):
            p, j = bad[0]
            raise InvalidParameters(f"co-design: gene {j} of genome {p} is {g[p, j]}; a genome must be finite")
        self._bounded(g)
        return g

    def _bounded(self, g: np.ndarray) -> None:
        """Genes beyond a million times their box (no value near overflow), as `Controller.check` bounds theta."""
        limit = controllers.Controller.THETA_LIMIT * np.maximum(1.0, np.maximum(np.abs(self.lower), np.abs(self.upper)))
        over = np.argwhere(np.abs(np.nan_to_num(g, nan=0.0)) > limit)
        if len(over):
            p, j = over[0]
            raise bodies.GenomeError(
                f"co-design: gene {j} of genome {p} is {g[p, j]:g}, beyond +-{limit[j]:g} (a million times its box, `bounds()`)"
            )

    def _controller(self, voxels: np.ndarray) -> controllers.Controller:
        return controllers.load(self.config.controller, len(voxels), self.control_period_s, voxels=voxels)

    def random(self, rng: np.random.Generator, size: int) -> np.ndarray:
        """`size` random genomes: the encoding's draw, then the controller's."""
        body = self.encoding.random(rng, size)
        if not self.n_controller_genes:
            return body
        return np.concatenate([body, self._probe.random(rng, size)], axis=1)

    def robot_for(self, body: bodies.Body) -> Robot:
        """The (cached) robot of a viable body; the cache keeps the `cache` most recently used."""
        robot = self._cache.get(body.key)
        if robot is not None:
            self._cache.move_to_end(body.key)
            return robot
        c = self._checked
        robot = Robot(body.morphology(), c.physics, c.sim, gravity=(0.0, 0.0, -float(self.config.env.gravity_norm)))
        self._cache[body.key] = robot
        if len(self._cache) > self._cache_size:
            self._cache.popitem(last=False)
        return robot

    def controller_for(self, robot: Robot) -> controllers.Controller:
        """The run's controller on `robot`'s body."""
        return self._controller(robot.morph.voxels)

    def theta(self, body: bodies.Body, genome: np.ndarray) -> np.ndarray:
        """The controller parameters of one genome on its decoded body."""
        if self.n_controller_genes:
            return genome[self.n_body_genes :]
        s0, ds = self._probe.s0, self._probe.delta_s
        out = np.empty(2 * body.n)
        out[0::2], out[1::2] = s0 + body.offset * ds, body.phase
        return out

    def best(self, genome: np.ndarray):
        """A run's best genome as a fixed body: (body, its controller's theta (1, n_params), the fixed config)."""
        body = self.encoding.decode(np.asarray(genome)[: self.n_body_genes])
        if not body.viable:
            raise config.ConfigError(
                f"morph.min_voxels: no body of the run had {self.encoding.min_voxels} voxels or more (the best has {body.n}): nothing to record"
            )
        return body, self.theta(body, np.asarray(genome))[None], fixed_config(self.config, body.voxels)

    def record(self, body: bodies.Body, genome: np.ndarray) -> dict:
        """best.json's `body`: how the best body came from its genome."""
        e = self.encoding
        return {
            "encoding": e.name,
            "grid": list(e.grid.shape),
            "min_voxels": e.min_voxels,
            "n_hidden": getattr(e, "n_hidden", None),
            "n_body_genes": self.n_body_genes,
            "genome": np.asarray(genome, dtype=np.float64).tolist(),
            "voxels": body.n,
            "dropped": body.dropped,
            "origin": list(body.origin),
            "phase": body.phase.tolist(),
            "offset": body.offset.tolist(),
        }

    def fitness(self, genomes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(fitness_mm, diverged) of `genomes`: what the optimiser maximises (`vsr_mj.search.problems`)."""
        r = self.evaluate(genomes)
        return r.fitness_mm, r.diverged

    def fixed(self, genome: np.ndarray, cfg):
        """The best genome as a fixed experiment: (its config, its `Parts`, its controller's theta
        (1, n), the record of its body) (`vsr_mj.search.problems`)."""
        body, theta, fixed = self.best(genome)
        cfg = OmegaConf.merge(fixed, {"resume": cfg.resume})
        return cfg, build(cfg, capacity=1, nthread=1), theta, self.record(body, genome)

    def evaluate(self, genomes: np.ndarray) -> CodesignResult:
        """Decode, group by body, simulate each group on its robot's Batch (module docstring)."""
        genomes = np.atleast_2d(np.asarray(genomes, dtype=np.float64))
        if genomes.shape[1] != self.n_genes:
            raise bodies.GenomeError(f"genomes: expected {self.n_genes} genes each, got shape {genomes.shape}")
        self._bounded(genomes)
        decoded = self.encoding.decode_all(genomes[:, : self.n_body_genes])
        P = len(genomes)
        fitness, diverged = np.full(P, WORST_FITNESS), np.zeros(P, dtype=bool)
        viable = np.array([b.viable for b in decoded], dtype=bool)
        groups: dict[bytes, list[int]] = {}
        for i, b in enumerate(decoded):
            if b.viable:
                groups.setdefault(b.key, []).append(i)
        misses = sum(key not in self._cache for key in groups)
        robots = {key: self.robot_for(decoded[ids[0]]) for key, ids in groups.items()}
        batches: dict[int | bytes, list[bytes]] = {}  # the bodies simulated together
        for key in groups:
            batches.setdefault(robots[key].n if self.grouped else key, []).append(key)
        for keys in batches.values():
            ids = [i for key in keys for i in groups[key]]
            which = np.array([t for t, key in enumerate(keys) for _ in groups[key]], dtype=np.int64)
            group = BodyGroup([robots[key] for key in keys]) if self.grouped else None
            first = robots[keys[0]]
            theta = np.array([self.theta(decoded[i], genomes[i]) for i in ids])
            for start in range(0, len(ids), self._capacity):
                part = slice(start, start + self._capacity)
                sel = ids[part]
                # a Batch of exactly these simulations (a millisecond to make): each step is then of all of them
                ev = Evaluator(first, self.controller_for(first), len(sel), self.nthread)
                got = ev.evaluate(theta[part], self.gravity, group=group, bodies=which[part] if group else None)
                fitness[sel], diverged[sel] = got.fitness_mm, got.diverged
        return CodesignResult(fitness, diverged, viable, decoded, misses)
