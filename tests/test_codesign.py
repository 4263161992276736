"""Co-design genomes (vsr_mj/search/codesign.py): a body's fitness is a run's, bodies are grouped, cached, refused."""

import numpy as np
import pytest

from vsr_mj.config import ConfigError, compose
from vsr_mj.evaluation.build import build
from vsr_mj.search.codesign import CodesignProblem

WORLD = ["sim=fast", "sim.n_sim=300"]


def as_fixed_body(body, theta, controller="nonsensing"):
    """The fitness of `theta` on `body` written as a morphology of one's own: the run's path."""
    cells = ",".join(f"[{x},{y},{z}]" for x, y, z in body.voxels.tolist())
    cfg = compose([f"controller={controller}", *WORLD, "morph.layers=null", f"morph.voxels=[{cells}]", "morph.name=mine"])
    parts = build(cfg, 1, 1)
    return parts.evaluator.evaluate(np.atleast_2d(theta), parts.gravity[parts.evolution]).fitness_mm[0]


@pytest.mark.parametrize("encoding", ["direct", "cppn"])
@pytest.mark.parametrize("controller", ["nonsensing", "distributed"])
def test_a_genomes_fitness_is_its_bodys_as_a_fixed_morphology(encoding, controller):
    problem = CodesignProblem([f"controller={controller}", *WORLD], encoding=encoding, grid=(4, 1, 3))
    genomes = problem.random(np.random.default_rng(1), 6)
    assert genomes.shape == (6, problem.n_genes) and ((genomes >= problem.lower) & (genomes <= problem.upper)).all()
    result = problem.evaluate(genomes)
    i = int(np.flatnonzero(result.viable)[0])
    body = result.bodies[i]
    assert result.fitness_mm[i] == as_fixed_body(body, problem.theta(body, genomes[i]), controller)  # bit for bit
    if controller == "nonsensing":  # the body's own actuation: rest sides and phases
        theta = problem.theta(body, genomes[i])
        assert np.array_equal(theta[1::2], body.phase) and np.allclose(theta[0::2], 0.01 + 0.001 * body.offset)


def test_individuals_of_one_body_share_a_robot_and_a_batch_and_get_what_they_would_alone():
    problem = CodesignProblem(["controller=distributed", *WORLD], grid=(3, 1, 2), capacity=4)
    g = problem.random(np.random.default_rng(2), 1)
    brains = problem.random(np.random.default_rng(3), 5)[:, problem.n_body_genes :]
    genomes = np.concatenate([np.repeat(g[:, : problem.n_body_genes], 5, axis=0), brains], axis=1)  # one body, 5 brains
    together = problem.evaluate(genomes)
    assert together.built == 1 and len({b.key for b in together.bodies}) == 1
    alone = [CodesignProblem(["controller=distributed", *WORLD], grid=(3, 1, 2), capacity=1).evaluate(x).fitness_mm[0] for x in genomes]
    assert np.array_equal(together.fitness_mm, alone) and np.ptp(alone) > 0  # 5 individuals > capacity 4: two Batches
    assert problem.evaluate(genomes).built == 0  # the second time: from the cache


def test_a_body_that_is_not_viable_gets_the_worst_fitness_without_a_robot():
    problem = CodesignProblem(["controller=nonsensing", *WORLD], grid=(3, 1, 2))
    genome = np.zeros((1, problem.n_genes))
    genome[0, 0::3] = -1.0  # direct: every presence gene off
    result = problem.evaluate(genome)
    assert not result.viable[0] and result.fitness_mm[0] == -np.inf and result.built == 0 and not problem._cache


def test_the_cache_keeps_the_most_recently_used_robots():
    problem = CodesignProblem(["controller=nonsensing", *WORLD], grid=(4, 1, 3), cache=2)
    result = problem.evaluate(problem.random(np.random.default_rng(4), 8))
    assert len({b.key for b in result.bodies if b.viable}) > 2 and len(problem._cache) == 2


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(overrides=["controller=sensing"]), "controller: 'sensing' does not fit any body"),
        (dict(overrides=["controller=nonsensing", "env=hilly"]), "env: 'hilly' has a terrain"),
        (dict(overrides=["controller=nonsensing", *WORLD], grid=(1, 1, 1)), "codesign"),
        (dict(overrides=["controller=nonsensing", *WORLD], encoding="lsystem"), "lsystem"),
        (dict(overrides=["controller=nonsensing", *WORLD], cache=0), "cache: must be an integer from 1 to 100000, got 0"),
    ],
)
def test_bad_arguments_name_what_is_wrong(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        CodesignProblem(**kwargs)


def test_genomes_of_the_wrong_length_are_refused():
    from vsr_mj.body.bodies import GenomeError

    problem = CodesignProblem(["controller=nonsensing", *WORLD], grid=(3, 1, 2))
    with pytest.raises(GenomeError, match=f"expected {problem.n_genes} genes"):
        problem.evaluate(np.zeros((2, problem.n_genes + 1)))


def test_the_readmes_codesign_example_runs_as_printed():
    from test_api import readme_block

    namespace = {}
    exec(compile(readme_block("### Bodies and brains from one genome"), "README.md", "exec"), namespace)  # noqa: S102
    result = namespace["result"]
    assert len(result.bodies) == 16 and result.viable.any() and np.isfinite(result.fitness_mm[result.viable]).all()


def test_an_encoding_that_never_makes_a_viable_body_is_refused_before_any_evaluation():
    from vsr_mj.config import ConfigError
    from vsr_mj.search.codesign import CodesignProblem

    with pytest.raises(ConfigError, match=r"morph.min_voxels: none of 256 random bodies in the 5x1x4 grid has 20 connected voxels"):
        CodesignProblem(["morph=direct", "controller=nonsensing", "morph.min_voxels=20"])
    assert CodesignProblem(["morph=direct", "controller=nonsensing", "morph.min_voxels=4"]).n_genes > 0


@pytest.mark.parametrize("encoding", ["direct", "cppn"])
def test_genes_near_overflow_are_refused_naming_them(encoding):
    import numpy as np

    from vsr_mj.body.bodies import GenomeError
    from vsr_mj.search.codesign import CodesignProblem

    c = CodesignProblem([f"morph={encoding}", "controller=nonsensing", "experiment=smoke"])
    g = np.zeros((2, c.n_params))
    for value in (1e308, 10.0**30):
        g[1, 0] = value
        with pytest.raises(GenomeError, match=r"gene 0 of genome 1 is .*beyond \+-"):
            c.evaluate(g)
