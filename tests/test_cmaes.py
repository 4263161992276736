"""ea=cmaes (vsr_mj/search/cmaes.py): AFPO's budget and records, resume bit for bit, a search that works."""

import importlib.util
import json

import numpy as np
import pytest
from conftest import SMALL, cli, compose_main, interrupted_run

from vsr_mj import main
from vsr_mj.config import ConfigError
from vsr_mj.controllers import SearchSpace
from vsr_mj.runs import checkpoint
from vsr_mj.search.cmaes import CMAES
from vsr_mj.system import records

# a look, not an import: cma imports scipy.stats and matplotlib (1.4 s), in every worker that collects this file
pytestmark = pytest.mark.skipif(importlib.util.find_spec("cma") is None, reason="cma is not installed (pip install 'vsr_mj[cmaes]')")

TINY = [*SMALL, "ea=cmaes", "ea.n_pop=5", "ea.n_gen=8", "sim.n_sim=300", "render.plot=false"]


def strip_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


def test_cmaes_finds_the_optimum_of_a_scaled_quadratic_inside_its_box():
    # Parameters of scales 1e-3 and 3 (the controllers' sides and phases): one sigma0 fits both.
    target = np.array([0.0104, 2.5, 0.0093, 4.0])
    scale = np.array([1e-3, 3.0, 1e-3, 3.0])
    space = SearchSpace(np.array([0.009, 0, 0.009, 0]), np.array([0.011, 6.3, 0.011, 6.3]), scale, np.zeros(4, dtype=bool))

    def evaluate(theta):
        return -(((theta - target) / scale) ** 2).sum(axis=1), np.zeros(len(theta), dtype=bool)

    rng = np.random.default_rng(0)
    es = CMAES(4, 8, 0.5, space, lambda r, n: r.uniform(space.lower, space.upper, (n, 4)), evaluate)
    pop, stats = es.initialise(rng)
    start = stats.best_fitness_mm
    for g in range(1, 40):
        pop, stats = es.step(pop, g, rng)
        assert space.contains(pop.theta).all()
    assert es.evaluations == 8 + 39 * 9
    assert stats.best_fitness_mm > -1e-6 > start  # from random to within 1e-3 scales of the optimum
    assert np.allclose(pop.theta[es.best(pop, rng)], target, atol=1e-3 * scale)


def test_a_cmaes_run_has_afpos_budget_and_records(tmp_path):
    runs = {}
    for ea in ("afpo", "cmaes"):
        out = tmp_path / ea
        res = cli("vsr_mj.main", *TINY, f"ea={ea}", "controller=nonsensing", f"hydra.run.dir={out}")
        assert res.returncode == 0, res.stderr
        runs[ea] = (records.read_json(out / records.RESULT), records.read_history(out / records.HISTORY))
    (ra, ha), (rc, hc) = runs["afpo"], runs["cmaes"]
    assert ra["evaluations"] == rc["evaluations"] == 5 + 8 * 6
    assert ha[0]["best_fitness_mm"] == hc[0]["best_fitness_mm"]  # generation 0: the same random individuals
    best = [h["best_fitness_mm"] for h in hc]
    assert best == sorted(best) and best[-1] > best[0]  # the archive keeps the best so far; the search found better
    assert rc["fitness_mm"] == best[-1]
    cfg = records.read_yaml(tmp_path / "cmaes" / records.CONFIG)
    assert cfg["ea"]["name"] == "cmaes" and cfg["ea"]["sigma0"] == 0.5


def test_the_default_run_folder_of_cmaes_is_beside_afpos():
    hc = compose_main(["ea=cmaes", "morph=biped"], return_hydra_config=True).hydra
    assert hc.run.dir == "outputs/biped-even-sensing-cmaes/seed0"
    assert hc.sweep.subdir == "biped-even-sensing-cmaes/seed0"
    assert compose_main(["morph=biped"], return_hydra_config=True).hydra.run.dir == "outputs/biped-even-sensing/seed0"


@pytest.mark.parametrize("controller", ["nonsensing", "sensing"])
def test_a_resumed_cmaes_run_equals_an_uninterrupted_one_at_another_thread_count(tmp_path, monkeypatch, controller):
    over = [*TINY, f"controller={controller}", "seed=3"]
    whole = main.run(compose_main([*over, "sim.nthread=1"]), tmp_path / "whole")
    killed = tmp_path / "killed"
    interrupted_run(compose_main([*over, "sim.nthread=2"]), killed, monkeypatch, after=3)
    ck = records.read_json(killed / records.CHECKPOINT)
    assert ck["generation"] == 3 and len(ck["optimiser"]["losses"]) == 3
    resumed = main.run(compose_main([*over, "sim.nthread=2", "resume=true"]), killed)
    assert resumed.fitness_mm == whole.fitness_mm and resumed.evaluations == whole.evaluations
    h = [strip_wall(records.read_history(d / records.HISTORY)) for d in (tmp_path / "whole", killed)]
    assert h[0] == h[1]
    assert records.read_json(killed / records.BEST)["theta"] == records.read_json(tmp_path / "whole" / records.BEST)["theta"]
    a, b = (records.read_json(d / records.CHECKPOINT) for d in (tmp_path / "whole", killed))
    assert a["optimiser"] == b["optimiser"] and a["theta"] == b["theta"] and a["rng"] == b["rng"]


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda o: o["losses"][0].__setitem__(0, -1e5), "does not give the recorded sample"),  # ranks changed
        (lambda o: o["losses"][1].__setitem__(0, -1e5), "does not give the recorded sample"),
        (lambda o: o["losses"][1].__setitem__(0, -1e9), r"a loss beyond 1e\+06 mm"),  # farther than any robot goes
        (lambda o: o["losses"].pop(), "losses of generations 1..2"),
        (lambda o: o.pop("seed"), "field optimiser"),
        (lambda o: o.__setitem__("y0", [float("nan")] * 8), "finite"),
    ],
)
def test_a_tampered_cmaes_state_is_refused_naming_the_field(tmp_path, monkeypatch, edit, message):
    over = [*TINY, "controller=nonsensing"]
    out = tmp_path / "run"
    interrupted_run(compose_main(over), out, monkeypatch, after=2)
    path = out / records.CHECKPOINT
    ck = json.loads(path.read_text())
    edit(ck["optimiser"])
    path.write_text(json.dumps(ck))
    with pytest.raises(ConfigError, match=message) as e:
        main.run(compose_main([*over, "resume=true"]), out)
    assert "checkpoint.json" in str(e.value) and not (out / records.RESULT).exists()


def test_an_afpo_checkpoint_has_no_optimiser_field_and_older_ones_still_resume(tmp_path, monkeypatch):
    out = tmp_path / "run"
    over = [*SMALL, "ea.n_gen=4", "controller=nonsensing", "render.plot=false"]
    interrupted_run(compose_main(over), out, monkeypatch, after=1)
    assert "optimiser" not in records.read_json(out / records.CHECKPOINT)
    assert "optimiser" in checkpoint.FIELDS and main.run(compose_main([*over, "resume=true"]), out).status == "complete"


def test_without_the_cma_package_the_error_says_how_to_install_it(tmp_path, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "cma", None)
    with pytest.raises(ConfigError, match=r"pip install 'vsr_mj\[cmaes\]'"):
        main.run(compose_main([*TINY, "controller=nonsensing"]), tmp_path / "run")
    assert not (tmp_path / "run").exists()


@pytest.mark.slow
def test_one_sweep_runs_both_optimisers_into_folders_of_their_own(tmp_path):
    res = cli("vsr_mj.main", "-m", *TINY[:-1], "ea=afpo,cmaes", "ea.n_gen=2", f"hydra.sweep.dir={tmp_path}")
    assert res.returncode == 0, res.stderr
    done = sorted(p.parent.parent.name for p in tmp_path.rglob(records.RESULT))
    assert done == ["worm-even-sensing", "worm-even-sensing-cmaes"]
    names = {records.read_yaml(tmp_path / d / "seed0" / records.CONFIG)["ea"]["name"] for d in done}
    assert names == {"afpo", "cmaes"}
