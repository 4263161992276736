"""The distributed sensing controller: |theta| per body, its equations, locality of the signals, runs and records."""

import numpy as np
import pytest
from conftest import BUILTINS, SMALL, cli, compose_main, gl_problem
from omegaconf import OmegaConf

from vsr_mj import controllers
from vsr_mj.body import morphology
from vsr_mj.config import ConfigError
from vsr_mj.controllers.distributed import SPEED_SCALE_M_S, Distributed
from vsr_mj.evaluation.build import build
from vsr_mj.system import records
from vsr_mj.views import replay

COMMON = dict(s0_m=0.01, delta_s_m=0.001, frequency_hz=40.0, control_period_s=1.4e-4)
STEPS = {(1, 0, 0): 0, (-1, 0, 0): 1, (0, 1, 0): 2, (0, -1, 0): 3, (0, 0, 1): 4, (0, 0, -1): 5}  # the docstring's directions


def make(morph="biped", **params):
    voxels = morphology.builtin(morph).voxels
    return Distributed(len(voxels), voxels=voxels, **COMMON, **params)


def reference(c: Distributed, theta, senses_per_step):
    """The docstring's equations, written out with plain numpy: sides (T, P, n)."""
    cells = [tuple(int(x) for x in v) for v in c.voxels]
    where = {v: i for i, v in enumerate(cells)}
    P, ns = len(theta), c.n_signals
    w1, b1, w2, b2 = c.unpack(theta)
    sent = np.zeros((P, c.n, 6, ns))  # sent[p, i, d]: what voxel i emitted across face d last step
    sides = []
    for k, senses in enumerate(senses_per_step):
        x = np.zeros((P, c.n, 4 + 6 * ns))
        x[:, :, 0] = (senses[:, :, 0] - 0.01) / 0.001
        x[:, :, 1] = senses[:, :, 1] / 0.1
        x[:, :, 2] = senses[:, :, 2] * 1.4e-4 / 0.1
        x[:, :, 3] = np.sin(2 * np.pi * 40.0 * k * 1.4e-4)
        for i, v in enumerate(cells):
            for step, d in STEPS.items():
                j = where.get(tuple(a + b for a, b in zip(v, step)))
                if j is not None:  # j sent it across its face toward i: the opposite of d
                    back = STEPS[tuple(-s for s in step)]
                    x[:, i, 4 + d * ns : 4 + (d + 1) * ns] = sent[:, j, back]
        new = np.empty_like(sent)
        out = np.empty((P, c.n))
        for p in range(P):
            y = np.tanh(np.maximum(x[p] @ w1[p].T + b1[p], 0) @ w2[p].T + b2[p])  # (n, 1 + 6 ns)
            out[p] = 0.01 + 0.001 * y[:, 0]
            new[p] = y[:, 1:].reshape(c.n, 6, ns)
        sent = new
        sides.append(out)
    return np.array(sides)


def run_policy(c, theta, senses_per_step):
    policy = c.bind(theta)
    out = np.empty((len(theta), c.n))
    return np.array([policy.act(k, s, out).copy() for k, s in enumerate(senses_per_step)])


def senses_like(rng, T, P, n):
    """Plausible senses: sides about s0, speeds of 0.1 m/s, accelerations of 0.1 m/s per step."""
    s = np.empty((T, P, n, 3))
    s[..., 0] = 0.01 + 0.001 * rng.normal(size=(T, P, n))
    s[..., 1] = 0.1 * rng.random((T, P, n))
    s[..., 2] = 0.1 / 1.4e-4 * rng.random((T, P, n))
    return s


@pytest.mark.parametrize("n_signals, hidden, size", [(1, 5, 97), (0, 5, 31), (2, 3, 103)])
def test_theta_is_the_same_size_on_every_body(n_signals, hidden, size):
    sizes = {m: make(m, n_signals=n_signals, hidden=hidden).n_params for m in (*BUILTINS, "block442")}
    assert set(sizes.values()) == {size} == {hidden * (6 + 12 * n_signals) + 1 + 6 * n_signals}


def test_outputs_are_the_docstring_equations_over_several_steps():
    rng = np.random.default_rng(0)
    for morph, ns in [("tripod", 1), ("block442", 2)]:
        c = make(morph, n_signals=ns)
        theta = c.random(rng, 3)
        senses = senses_like(rng, 6, 3, c.n)
        np.testing.assert_allclose(run_policy(c, theta, senses), reference(c, theta, senses), rtol=0, atol=1e-15)


def test_a_change_in_one_voxel_reaches_its_face_neighbours_one_step_later_and_no_one_else():
    c = make("tripod")
    rng = np.random.default_rng(1)
    theta = c.random(rng, 1)
    senses = senses_like(rng, 4, 1, c.n)
    base = run_policy(c, theta, senses)
    i = 4  # the top row's middle voxel (2, 0, 1): neighbours at -x, +x and below
    assert tuple(c.voxels[i]) == (2, 0, 1)
    kicked = senses.copy()
    kicked[1, 0, i] *= 1.5  # voxel i alone senses something else at step 1
    changed = np.abs(run_policy(c, theta, kicked) - base)[:, 0] > 1e-12  # (T, n)
    nbrs = {int(j) for j in c.neighbours[i] if j >= 0}
    assert nbrs == {2, 3, 5}  # (1, 0, 1), (2, 0, 0), (3, 0, 1)
    assert not changed[0].any()
    assert set(np.flatnonzero(changed[1])) == {i}  # its own side at once
    assert set(np.flatnonzero(changed[2])) == nbrs  # through its signals a step later, and only there
    # A step later the neighbours' changed signals reach their own neighbours (i among them): the
    # network keeps no memory but the signals in flight, so the change moves one face a step.
    assert set(np.flatnonzero(changed[3])) == {int(k) for j in nbrs for k in c.neighbours[j] if k >= 0} == {1, 4, 7}


def test_a_signal_sent_toward_plus_x_is_read_from_minus_x_at_the_next_step():
    # h = 1, ns = 1. Every voxel sends tanh(1) across its +x face, nothing elsewhere; its hidden
    # unit is relu(its -x input); its side is s0 + ds tanh(hidden).
    c = make("biped", n_signals=1, hidden=1)
    w1, b1, w2, b2 = (np.zeros_like(a) for a in c.unpack(np.zeros((1, c.n_params))))
    w1[0, 0, 4 + 1] = 1.0  # input 4 + d ns, d = 1 (-x)
    w2[0, 0, 0] = 1.0  # the side follows the hidden unit
    b2[0, 1 + 0] = 1.0  # output 1 + d ns, d = 0 (+x): a constant tanh(1)
    theta = np.concatenate([a.reshape(1, -1) for a in (w1, b1, w2, b2)], axis=1)
    sides = run_policy(c, theta, np.full((3, 1, c.n, 3), 0.01))[:, 0]
    has_minus_x = np.array([tuple(v - [1, 0, 0]) in {tuple(u) for u in c.voxels} for v in c.voxels])
    assert has_minus_x.tolist() == [False, False, True, True, False, True]  # the top row but its first voxel
    np.testing.assert_array_equal(sides[0], np.full(c.n, 0.01))  # no signals at k = 0
    expected = np.where(has_minus_x, 0.01 + 0.001 * np.tanh(np.tanh(1.0)), 0.01)
    np.testing.assert_allclose(sides[1], expected, rtol=0, atol=1e-16)
    np.testing.assert_allclose(sides[2], expected, rtol=0, atol=1e-16)


@pytest.mark.parametrize("morph", [*BUILTINS, "block442"])
def test_a_face_without_a_neighbour_reads_zero(morph):
    # Every voxel sends 1/2 across every face and sums what it reads: its side counts its neighbours.
    c = make(morph, n_signals=1, hidden=1)
    w1, b1, w2, b2 = (np.zeros_like(a) for a in c.unpack(np.zeros((1, c.n_params))))
    w1[0, 0, 4:] = 1.0
    w2[0, 0, 0] = 0.1
    b2[0, 1:] = np.arctanh(0.5)
    theta = np.concatenate([a.reshape(1, -1) for a in (w1, b1, w2, b2)], axis=1)
    sides = run_policy(c, theta, np.full((2, 1, c.n, 3), 0.01))[1, 0]
    bonds = morphology.builtin(morph).bonds()
    degree = np.bincount(bonds[:, :2].ravel(), minlength=c.n)
    np.testing.assert_allclose(sides, 0.01 + 0.001 * np.tanh(0.1 * 0.5 * degree), rtol=1e-14)


def test_without_signals_each_voxel_is_the_same_function_of_its_own_senses():
    c = make("tripod", n_signals=0)
    rng = np.random.default_rng(2)
    theta = c.random(rng, 2)
    senses = senses_like(rng, 1, 2, c.n)
    perm = rng.permutation(c.n)
    a, b = run_policy(c, theta, senses)[0], run_policy(c, theta, senses[:, :, perm])[0]
    np.testing.assert_array_equal(b, a[:, perm])


def test_a_policy_starts_over_at_step_zero_and_individuals_do_not_depend_on_each_other():
    c = make("biped")
    rng = np.random.default_rng(3)
    theta = c.random(rng, 5)
    senses = senses_like(rng, 5, 5, c.n)
    policy, out = c.bind(theta), np.empty((5, c.n))
    first = [policy.act(k, s, out).copy() for k, s in enumerate(senses)]
    again = [policy.act(k, s, out).copy() for k, s in enumerate(senses)]  # the same policy, k = 0 again
    np.testing.assert_array_equal(first, again)
    alone = run_policy(c, theta[3:4], senses[:, 3:4])
    np.testing.assert_array_equal(alone[:, 0], np.array(first)[:, 3])  # bit for bit, in a population of 1


def test_normalisation_is_the_gyms():
    gym = pytest.importorskip("vsr_mj.gym")
    assert SPEED_SCALE_M_S == gym.SPEED_SCALE_M_S
    c = make("worm")
    np.testing.assert_array_equal(c.centre, [0.01, 0.0, 0.0])
    np.testing.assert_allclose(c.scale, [0.001, 0.1, 0.1 / 1.4e-4])
    raw = make("worm", normalize=False)
    np.testing.assert_array_equal(raw.centre, 0.0)
    np.testing.assert_array_equal(raw.scale, 1.0)


def test_search_space_holds_the_random_draws():
    c = make("tripod", init_range=0.5)
    space = c.search_space()
    assert space.lower.shape == (97,) and (space.upper == 5.0).all() and (space.lower == -5.0).all() and (space.scale == 0.5).all()
    assert space.contains(c.random(np.random.default_rng(0), 200)).all() and not space.periodic.any()


def _cfg(cls="vsr_mj.controllers.distributed.Distributed", **params):
    return OmegaConf.create(dict(name="x", cls=cls, s0_m=0.01, delta_s_m=0.001, frequency_hz=40.0, params=params))


@pytest.mark.parametrize(
    "params, message",
    [
        ({"n_signals": -1}, "controller.params.n_signals: must be an integer >= 0"),
        ({"n_signals": 1.5}, "controller.params.n_signals"),
        ({"hidden": 0}, "controller.params.hidden: must be an integer >= 1"),
        ({"init_range": 0.0}, "controller.params.init_range: must be a finite number > 0"),
        ({"normalize": "yes"}, "controller.params.normalize: must be true or false"),
        ({"hiden": 5}, r"controller.params: Distributed rejects \['hiden'\]"),
        ({"voxels": [[0, 0, 0]]}, r"controller.params: Distributed rejects \['voxels'\]"),
    ],
)
def test_config_errors_name_the_key(params, message):
    voxels = morphology.builtin("worm").voxels
    with pytest.raises(ConfigError, match=message):
        controllers.load(_cfg(**params), 4, 1e-4, voxels=voxels)


def test_load_gives_the_body_only_to_controllers_that_need_it():
    with pytest.raises(ValueError, match="needs voxels="):
        controllers.load(_cfg(), 4, 1e-4)
    worm = morphology.builtin("worm").voxels
    assert controllers.load(_cfg(), 4, 1e-4, voxels=worm).neighbours[:, :2].tolist() == [[1, -1], [2, 0], [3, 1], [-1, 2]]
    from conftest import ROOT

    node = OmegaConf.merge(_cfg(), OmegaConf.load(ROOT / "tests" / "conf" / "controller" / "constant.yaml"))
    assert type(controllers.load(node, 4, 1e-4, voxels=worm)).__name__ == "Constant"  # takes no voxels=, gets none
    assert controllers.load(_cfg("vsr_mj.controllers.sensing.Sensing"), 4, 1e-4, voxels=worm).n_params == 58


def test_a_bad_param_on_the_command_line_is_refused_naming_its_key(tmp_path):
    res = cli("vsr_mj.main", *SMALL, "controller=distributed", "controller.params.hidden=0", f"hydra.run.dir={tmp_path / 'run'}")
    assert res.returncode == 2 and "controller.params.hidden: must be an integer >= 1" in res.stderr
    assert not {records.RESULT, records.BEST, records.HISTORY} & {p.name for p in (tmp_path / "run").glob("*")}


@pytest.mark.parametrize("morph", BUILTINS)
def test_random_individuals_move_through_the_evaluator(morph):
    b = build(compose_main([f"morph={morph}", "controller=distributed", "sim=fast"]), 6)
    assert b.controller.n_params == 97 and b.controller.voxels.tolist() == b.robot.morph.voxels.tolist()
    theta = b.controller.random(np.random.default_rng(0), 6)
    ev = b.evaluator.evaluate(theta, b.gravity[b.evolution])
    assert np.isfinite(ev.fitness_mm).all() and (np.abs(ev.fitness_mm) > 0.01).sum() >= 3


@pytest.fixture(scope="module")
def distributed_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("distributed") / "run"
    res = cli("vsr_mj.main", *SMALL, "controller=distributed", "morph=biped", f"hydra.run.dir={d}")
    assert res.returncode == 0, res.stderr
    return d


def test_a_cli_run_writes_its_records_and_a_finished_run_resumes_to_its_report(distributed_run):
    d = distributed_run
    assert {records.CONFIG, records.HISTORY, records.BEST, records.CHECKPOINT, records.RESULT} <= {p.name for p in d.iterdir()}
    best = records.read_json(d / records.BEST)
    assert best["n_params"] == len(best["theta"]) == 97 and best["config"]["controller"]["name"] == "distributed"
    res = cli("vsr_mj.main", *SMALL, "controller=distributed", "morph=biped", "resume=true", f"hydra.run.dir={d}")
    assert res.returncode == 0, res.stderr
    assert "already finished" in res.stdout + res.stderr
    assert records.read_json(d / records.BEST) == best


def test_the_best_re_evaluates_bit_for_bit_from_its_record(distributed_run):
    best = records.read_json(distributed_run / records.BEST)
    parts = build(OmegaConf.create(best["config"]), 1)
    ev = parts.evaluator.evaluate(np.array([best["theta"]]), parts.gravity[best["evolution_scenario"]])
    assert ev.fitness_mm[0] == best["fitness_mm"]
    traj = records.read_npz(distributed_run / records.TRAJECTORIES)
    rep = replay.replay(distributed_run)
    np.testing.assert_array_equal(rep.com, traj[f"com_{best['evolution_scenario']}"])


def test_a_distributed_run_renders(distributed_run, tmp_path, needs_gl):
    assert gl_problem() is None
    res = cli("vsr_mj.render", str(distributed_run), "--no-video")
    assert res.returncode == 0, res.stderr
    assert list(distributed_run.glob("*.png"))
