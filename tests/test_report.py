"""The report package: runs and their rules, tables against direct computations, descriptors and MDS,
figures, and the report of real and broken sweeps."""

import json
import math

import numpy as np
import pytest
from conftest import cli, crafted
from scipy import stats

from vsr_mj import report
from vsr_mj.config import compose
from vsr_mj.evaluation.build import build
from vsr_mj.report import tables
from vsr_mj.system import records


def make_run(
    root, morph, ctrl, env, seed, fitness, validation=None, n_sim=100, gens=3, status=None, nan_traj=(), history=None, config=None, sub=""
):
    """A finished run folder (under root/sub). fitness (or a validation distance) None: diverged there, status "diverged"
    and that trajectory NaN after step n_sim // 2, as are the trajectories of the scenarios in `nan_traj`; `history`: the
    best_fitness_mm per generation; `config`: more config.yaml keys, {dotted key: value}."""
    from omegaconf import OmegaConf

    d = root / sub / f"{morph}-{env}-{ctrl}" / f"seed{seed}"
    d.mkdir(parents=True)
    evo = "flat" if env == "even" else "uneven"
    cfg = {"morph": {"name": morph}, "controller": {"name": ctrl}, "env": {"name": env, "evolution": evo}, "seed": seed}
    for key, v in (config or {}).items():
        node = cfg
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = v
    (d / records.CONFIG).write_text(OmegaConf.to_yaml(OmegaConf.create(cfg)))
    val = {k: {"distance_mm": v, "rho": None if v is None or fitness is None else v / fitness} for k, v in (validation or {}).items()}
    status = status or ("diverged" if fitness is None else "complete")
    fields = dict(summary="", age=0, evaluations=0, simulations=0, diverged=0, wall_s=0.0, fingerprint="")
    records.write_json(d / records.RESULT, {"status": status, "fitness_mm": fitness, "validation": val, **fields})
    best = history or [-math.inf if fitness is None else fitness * (g + 1) / gens for g in range(gens)]
    hist = [
        dict(
            generation=g,
            evaluations=g,
            simulations=g,
            best_fitness_mm=b,
            best_age=0,
            median_fitness_mm=0.0 if math.isfinite(b) else -math.inf,
            front_size=1,
            diverged=0,
            wall_s=0.0,
        )
        for g, b in enumerate(best)
    ]
    records.write_csv(d / records.HISTORY, records.HISTORY_COLUMNS, hist)
    t = np.arange(n_sim + 1)
    f = 0.0 if fitness is None else fitness
    com = np.stack([f * 1e-3 * t / n_sim, 0 * t, 0.005 + 1e-4 * np.sin(2 * np.pi * (3 + seed) * t / n_sim)], axis=1)

    def traj(blew_up):
        c = com.copy()
        if blew_up:
            c[n_sim // 2 + 1 :] = np.nan
        return c

    trajs = {f"com_{evo}": traj(fitness is None or evo in nan_traj)}
    for k, v in (validation or {}).items():
        trajs[f"com_{k}"] = traj(v is None or k in nan_traj)
    records.write_npz(d / records.TRAJECTORIES, **trajs)
    return d


EVEN = {  # morph -> controller -> fitness per seed (ties included)
    "worm": {"nonsensing": [10.0, 12.0, 12.0, 9.0], "sensing": [30.0, 12.0, 45.0, 50.0]},
    "biped": {"nonsensing": [5.0, 6.0], "sensing": [7.0]},  # n = 1: sd and p are n/a
}


@pytest.fixture
def synthetic(tmp_path):
    for morph, by_ctrl in EVEN.items():
        for ctrl, fits in by_ctrl.items():
            for s, f in enumerate(fits):
                make_run(tmp_path, morph, ctrl, "even", s, f)
    unev = {
        "nonsensing": [(20.0, {"flat": 22.0, "step": 18.0, "sin": 15.0}), (24.0, {"flat": 20.0, "step": 25.0, "sin": 10.0})],
        "sensing": [
            (40.0, {"flat": 60.0, "step": 44.0, "sin": 30.0}),
            (50.0, {"flat": 55.0, "step": 70.0, "sin": 20.0}),
            (45.0, {"flat": 45.0, "step": 50.0, "sin": 40.0}),
        ],
    }
    for ctrl, runs in unev.items():
        for s, (f, v) in enumerate(runs):
            make_run(tmp_path, "tripod", ctrl, "uneven", s, f, v)
    return tmp_path, unev


def test_table2_equals_direct_computation(synthetic):
    root, _ = synthetic
    rows = {r.morph: r for r in report.table2(report.load(root).runs)}
    w = rows["worm"]
    ns, se = EVEN["worm"]["nonsensing"], EVEN["worm"]["sensing"]
    assert w.cells["nonsensing"].mean == pytest.approx(np.mean(ns)) and w.cells["nonsensing"].sd == pytest.approx(np.std(ns, ddof=1))
    assert w.cells["sensing"].mean == pytest.approx(np.mean(se)) and w.cells["sensing"].n == 4 and w.cells["sensing"].rho is None
    assert w.p_value == pytest.approx(stats.mannwhitneyu(ns, se, alternative="two-sided").pvalue)
    b = rows["biped"]
    assert b.cells["sensing"].n == 1 and math.isnan(b.cells["sensing"].sd) and math.isnan(b.p_value)
    cols = [f"{c}_{k}" for c in ("nonsensing", "sensing") for k in ("mean", "sd", "n", "diverged")]
    assert list(w.flat()) == ["morph", *cols, "p_value"] and w.flat()["sensing_n"] == 4  # the CSV columns
    md = report.table2_markdown(list(rows.values()))
    assert "| biped | 5.5 | 0.7 | 2 (0) | 7.0 | n/a | 1 (0) | n/a |" in md


def test_table3_rho_and_p_values(synthetic):
    root, unev = synthetic
    rows = {(r.measure, r.morph): r for r in report.table3(report.load(root).runs)}
    for sc in ("flat", "step", "sin"):
        r = rows[(sc, "tripod")]
        for ctrl, runs in unev.items():
            d = [v[sc] for _, v in runs]
            f = [fit for fit, _ in runs]
            assert r.cells[ctrl].mean == pytest.approx(np.mean(d))
            assert r.cells[ctrl].rho == pytest.approx(np.mean(d) / np.mean(f))
        a = [v[sc] for _, v in unev["nonsensing"]]
        b = [v[sc] for _, v in unev["sensing"]]
        assert r.p_value == pytest.approx(stats.mannwhitneyu(a, b, alternative="two-sided").pvalue)
    import csv

    report.write_table_csv(root / "t3.csv", list(rows.values()))
    got = {(r["measure"], r["morph"]): r for r in csv.DictReader(open(root / "t3.csv"))}
    assert float(got[("sin", "tripod")]["sensing_rho"]) == pytest.approx(rows[("sin", "tripod")].cells["sensing"].rho)
    assert got[("fitness", "tripod")]["sensing_rho"] == ""  # fitness rows have no rho
    fit = rows[("fitness", "tripod")]
    assert fit.cells["sensing"].mean == pytest.approx(45.0) and fit.cells["nonsensing"].sd == pytest.approx(np.std([20, 24], ddof=1))
    assert fit.cells["sensing"].rho is None and "sensing_rho" not in fit.flat()


def test_descriptor_of_a_sinusoid_peaks_at_its_frequency():
    n = 1000
    t = np.arange(n + 1)
    com = np.stack([0 * t, 0 * t, np.sin(2 * np.pi * 7 * t / n)], axis=1)
    d = report.descriptor(com)
    assert d.shape == (2 * n,)
    z = d[n:]
    assert int(np.argmax(z[: n // 2])) == 7


def test_mds_has_one_point_per_run_and_is_deterministic():
    rng = np.random.default_rng(0)
    desc = rng.normal(size=(9, 40))
    a, b = report.embed(desc, seed=3), report.embed(desc, seed=3)
    assert a.shape == (9, 2)
    np.testing.assert_array_equal(a, b)
    s = report.spread(desc, ["sensing"] * 4 + ["nonsensing"] * 5)
    inner = desc[:4]
    pair = [np.linalg.norm(inner[i] - inner[j]) for i in range(4) for j in range(i + 1, 4)]
    assert s["sensing_within"] == pytest.approx(np.mean(pair))
    assert s["between_centres"] == pytest.approx(np.linalg.norm(desc[:4].mean(0) - desc[4:].mean(0)))


# The files of a report on one group of runs (today's names, no group suffix).
ONE_GROUP_FILES = (
    "table2.md",
    "table2.csv",
    "table3.md",
    "table3.csv",
    "fig2_even.png",
    "fig2_even.svg",
    "fig2_uneven.png",
    "fig2_uneven.svg",
    "fig5.png",
    "fig5.svg",
    "fig6.png",
    "fig6.svg",
    "behaviour.csv",
    "runs.csv",
    "report.md",
)


def test_report_writes_every_file_and_lists_broken_runs(synthetic):
    root, _ = synthetic
    broken = root / "worm-even-sensing" / "seed9"
    broken.mkdir()
    (broken / records.CONFIG).write_text("morph: {name: worm}\n")
    records.write_json(broken / records.CHECKPOINT, {"generation": 7})
    bad = make_run(root, "worm", "sensing", "even", 8, 1.0)
    (bad / records.RESULT).write_text("{ not json")
    files = report.write_report(root)
    for name in ONE_GROUP_FILES:
        assert (root / "report" / name).exists(), name
    md = (root / "report" / "report.md").read_text()
    assert "seed9" in md and "checkpoint after generation 7" in md and "seed8" in md and "failed to read" in md
    assert "| even | worm | sensing | 4 |" in md  # the run counts
    assert files["report.md"] == root / "report" / "report.md"


@pytest.mark.slow
def test_report_on_a_real_smoke_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    res = cli(
        "vsr_mj.main",
        "-m",
        "experiment=smoke",
        "controller=sensing,nonsensing",
        "seed=0,1",
        f"hydra.sweep.dir={sweep}",
        "hydra/launcher=joblib",
    )
    assert res.returncode == 0, res.stderr
    out = tmp_path / "rep"
    res = cli("vsr_mj.report", str(sweep), "--out", str(out))
    assert res.returncode == 0, res.stderr
    for name in ("table2.md", "table3.md", "fig2_even.png", "fig5.png", "behaviour.csv", "robustness.csv", "robustness.png", "report.md"):
        assert (out / name).exists(), name
    md = (out / "report.md").read_text()
    assert "robust (dt/2)" in (out / "table2.md").read_text() and "robust (dt/2)" in md  # the robustness column
    cards = {(r["controller"], r["seed"]): r for r in _csv(out / "robustness.csv")}
    bests = list(sweep.rglob("best.json"))
    assert len(cards) == 4 == len(bests) and all((b.parent / "robustness.json").is_file() for b in bests)  # cached beside the records
    t2 = _csv(out / "table2.csv")[0]
    assert int(t2["sensing_carded"]) == 2 and int(t2["sensing_robust"]) == sum(cards[("sensing", s)]["verdict"] == "robust" for s in "01")
    assert "4 complete runs" in md and "| even | worm | nonsensing | 2 |" in md and "| even | worm | sensing | 2 |" in md
    budget = "`ea.name=afpo ea.n_pop=4 ea.n_gen=2 sim=custom (sim.timestep_s=0.00014, sim.n_sim=200)`: 4 runs."
    assert f"Budget (each run's config.yaml): {budget}" in md  # experiment=smoke's, as its config.yaml has it
    rows = _csv(out / "runs.csv")  # one per run, each best re-evaluates from its row alone
    assert sorted((r["controller"], r["seed"]) for r in rows) == [
        ("nonsensing", "0"),
        ("nonsensing", "1"),
        ("sensing", "0"),
        ("sensing", "1"),
    ]
    assert {(r["physics"], r["sim"], r["n_pop"], r["n_gen"]) for r in rows} == {("voxelyze", "custom", "4", "2")}
    for r in rows:
        parts = build(compose(["experiment=smoke", f"controller={r['controller']}", f"seed={r['seed']}"]), 1)
        theta = np.array([json.loads(r["theta"])])
        assert parts.evaluator.evaluate(theta, parts.gravity[parts.evolution]).fitness_mm[0] == float(r["fitness_mm"])
        assert float(cards[(r["controller"], r["seed"])]["nominal_mm"]) == float(r["fitness_mm"])  # each card's nominal is the record's
    res = cli("vsr_mj.report", str(tmp_path / "nowhere"))
    assert res.returncode == 2 and "no such folder" in res.stderr


@pytest.fixture
def divergent(tmp_path):
    """A sweep with diverged runs of every kind; returns (root, the expected (n, diverged) per table cell)."""
    mk = lambda *a, **k: make_run(tmp_path, *a, **k)
    for s, f in enumerate([10.0, 12.0, 9.0]):
        mk("worm", "nonsensing", "even", s, f)
    mk("worm", "nonsensing", "even", 3, None)  # null fitness, status diverged
    mk("worm", "sensing", "even", 0, 30.0)
    mk("worm", "sensing", "even", 1, 40.0, history=[-math.inf, -math.inf, 40.0])  # first generations all diverged
    mk("worm", "sensing", "even", 2, 50.0, nan_traj={"flat"})  # finite fitness, NaN trajectory: diverged
    mk("worm", "sensing", "even", 3, 45.0, status="diverged")  # any status but complete: diverged
    for ctrl, seeds in (("nonsensing", 2), ("sensing", 1)):  # a morphology whose every run diverged
        for s in range(seeds):
            mk("biped", ctrl, "even", s, None)
    mk("tripod", "nonsensing", "uneven", 0, 20.0, {"flat": 22.0, "step": 18.0, "sin": 15.0})
    mk("tripod", "nonsensing", "uneven", 1, 24.0, {"flat": 20.0, "step": None, "sin": 10.0})
    mk("tripod", "nonsensing", "uneven", 2, None, {"flat": None, "step": None, "sin": None})
    mk("tripod", "nonsensing", "uneven", 3, None, {"flat": 5.0, "step": None, "sin": None})  # fitness diverged, flat did not
    mk("tripod", "sensing", "uneven", 0, 40.0, {"flat": 60.0, "step": 44.0, "sin": 30.0})
    mk("tripod", "sensing", "uneven", 1, 50.0, {"flat": 55.0, "step": 70.0, "sin": None})
    mk("tripod", "sensing", "uneven", 2, 45.0, {"flat": 45.0, "step": 50.0, "sin": 40.0}, nan_traj={"step"})
    expected2 = {("worm", "nonsensing"): (3, 1), ("worm", "sensing"): (2, 2), ("biped", "nonsensing"): (0, 2), ("biped", "sensing"): (0, 1)}
    expected3 = {
        ("fitness", "nonsensing"): (2, 2),
        ("fitness", "sensing"): (3, 0),
        ("flat", "nonsensing"): (3, 1),
        ("flat", "sensing"): (3, 0),
        ("step", "nonsensing"): (1, 3),
        ("step", "sensing"): (2, 1),
        ("sin", "nonsensing"): (2, 2),
        ("sin", "sensing"): (2, 1),
    }
    return tmp_path, expected2, expected3


def _csv(path):
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_measured_is_the_one_rule(divergent):
    root, _, _ = divergent
    runs = {(r.morph, r.controller, r.seed): r for r in report.load(root).runs}
    assert report.measured(runs[("worm", "sensing", 0)]) == 30.0
    for key in [("worm", "nonsensing", 3), ("worm", "sensing", 2), ("worm", "sensing", 3)]:
        assert math.isnan(report.measured(runs[key])), key
    r = runs[("tripod", "sensing", 2)]
    assert report.measured(r, "flat") == 45.0 and math.isnan(report.measured(r, "step"))  # NaN trajectory, finite distance
    assert report.measured(r, "nowhere") is None
    assert report.diverged_in(runs[("tripod", "nonsensing", 3)]) == ["fitness", "step", "sin"]
    assert report.diverged_in(runs[("worm", "sensing", 1)]) == []


def test_tables_count_diverged_runs(divergent):
    root, expected2, expected3 = divergent
    report.write_report(root)
    t2 = {r["morph"]: r for r in _csv(root / "report" / "table2.csv")}
    for (morph, c), (n, k) in expected2.items():
        assert (int(t2[morph][f"{c}_n"]), int(t2[morph][f"{c}_diverged"])) == (n, k), (morph, c)
    assert float(t2["worm"]["nonsensing_mean"]) == pytest.approx(np.mean([10, 12, 9]))
    assert float(t2["worm"]["sensing_mean"]) == pytest.approx(35.0)
    assert t2["biped"]["nonsensing_mean"] == "" and t2["biped"]["p_value"] == ""
    t3 = {r["measure"]: r for r in _csv(root / "report" / "table3.csv")}
    for (measure, c), (n, k) in expected3.items():
        assert (int(t3[measure][f"{c}_n"]), int(t3[measure][f"{c}_diverged"])) == (n, k), (measure, c)
    # flat, nonsensing: the distance over the 3 kept runs, rho over those of them whose fitness is kept (seeds 0, 1)
    assert float(t3["flat"]["nonsensing_mean"]) == pytest.approx(np.mean([22, 20, 5]))
    assert float(t3["flat"]["nonsensing_rho"]) == pytest.approx(np.mean([22, 20]) / np.mean([20, 24]))
    assert float(t3["sin"]["sensing_rho"]) == pytest.approx(np.mean([30, 40]) / np.mean([40, 45]))
    assert t3["step"]["nonsensing_sd"] == "" and t3["step"]["p_value"] == ""  # one kept run: no sd, no U test
    assert float(t3["sin"]["p_value"]) == pytest.approx(stats.mannwhitneyu([15, 10], [30, 40], alternative="two-sided").pvalue)
    md = (root / "report" / "table2.md").read_text()
    assert "n (diverged)" in md and "| biped | n/a | n/a | 0 (2) | n/a | n/a | 0 (1) | n/a |" in md
    assert "| worm | 10.3 | 1.5 | 3 (1) | 35.0 | 7.1 | 2 (2) |" in md


def test_figures_leave_out_what_the_tables_leave_out(divergent):
    root, expected2, expected3 = divergent
    runs = report.load(root).runs
    files = report.write_report(root)
    for name in ("fig2_even.png", "fig2_uneven.svg", "fig5.png", "fig5.svg", "fig6.png", "fig6.svg"):
        assert name in files and (root / "report" / name).stat().st_size > 0, name
    t2 = {r.morph: r for r in report.table2(runs)}
    t3 = {(r.measure, r.morph): r for r in report.table3(runs)}
    curves = {(cv.morph, cv.controller): cv for cv in report.fitness_curves(runs, "even")}
    assert {k: (cv.n, cv.diverged) for k, cv in curves.items()} == expected2
    for (morph, c), cv in curves.items():
        assert (cv.n, cv.diverged) == (t2[morph].cells[c].n, t2[morph].cells[c].diverged)
    ws = curves[("worm", "sensing")]  # seeds 0 (10, 20, 30) and 1 (-inf, -inf, 40)
    np.testing.assert_allclose(ws.mean, [10.0, 20.0, 35.0])
    np.testing.assert_allclose(ws.sd, [0.0, 0.0, np.std([30, 40], ddof=1)])
    up = {cv.controller: cv for cv in report.fitness_curves(runs, "uneven")}
    assert (up["nonsensing"].n, up["nonsensing"].diverged) == expected3[("fitness", "nonsensing")]
    even = report.behaviour_panels(runs, "even", lambda rs: ["fitness"])
    uneven = report.behaviour_panels(runs, "uneven", lambda rs: ["flat", "step", "sin"])
    assert {(p.morph, p.scenario) for p in even} == {("worm", "flat"), ("biped", "flat")}
    assert len(uneven) == 3
    for p, row in [(p, t2[p.morph]) for p in even] + [(p, t3[(p.measure, p.morph)]) for p in uneven]:
        assert list(p.diverged) == ["nonsensing", "sensing"]
        for c in ("nonsensing", "sensing"):
            assert p.diverged[c] == p.spread[f"{c}_diverged"] == row.cells[c].diverged, (p.morph, p.measure, c)
            assert p.spread[f"{c}_n"] == row.cells[c].n == p.labels.count(c), (p.morph, p.measure, c)
        assert p.xy.shape == (len(p.labels), 2) and np.isfinite(p.xy).all()
    bio = next(p for p in even if p.morph == "biped")
    assert bio.labels == [] and math.isnan(bio.spread["between_centres"])
    beh = {(r["env"], r["morph"], r["scenario"]): r for r in _csv(root / "report" / "behaviour.csv")}
    assert beh[("uneven", "tripod", "step")]["nonsensing_diverged"] == "3" and beh[("uneven", "tripod", "step")]["sensing_n"] == "2"
    assert beh[("even", "biped", "flat")]["sensing_diverged"] == "1" and beh[("even", "biped", "flat")]["sensing_n"] == "0"


def test_report_lists_diverged_runs(divergent):
    root, _, _ = divergent
    broken = root / "worm-even-sensing" / "seed9"
    broken.mkdir()
    (broken / records.CONFIG).write_text("morph: {name: worm}\n")
    report.write_report(root)
    md = (root / "report" / "report.md").read_text()
    assert "7 complete runs; 11 diverged" in md and "1 incomplete or failed" in md
    assert "| even | worm | sensing | 4 | 2 |" in md and "| even | biped | nonsensing | 2 | 2 |" in md
    section = md.split("## Diverged runs")[1].split("## Incomplete")[0]
    listed = {line.split("`")[1]: line.split("`: ")[1] for line in section.splitlines() if line.startswith("- `")}
    assert len(listed) == 11
    assert listed[str(root / "tripod-uneven-nonsensing" / "seed3")] == "fitness, step, sin (status: diverged)"
    assert listed[str(root / "tripod-uneven-sensing" / "seed2")] == "step"
    assert listed[str(root / "worm-even-sensing" / "seed2")] == "fitness"
    assert listed[str(root / "worm-even-sensing" / "seed3")] == "fitness (status: diverged)"
    assert str(root / "worm-even-sensing" / "seed1") not in listed  # -inf only in early generations


def test_report_on_a_sweep_where_every_run_diverged(tmp_path):
    for s in range(2):
        make_run(tmp_path, "worm", "sensing", "even", s, None)
    make_run(tmp_path, "worm", "nonsensing", "even", 0, None)
    make_run(tmp_path, "tripod", "sensing", "uneven", 0, None, {"flat": None, "step": None})
    files = report.write_report(tmp_path)
    t2 = _csv(tmp_path / "report" / "table2.csv")[0]
    assert (t2["sensing_n"], t2["sensing_diverged"], t2["nonsensing_n"], t2["nonsensing_diverged"]) == ("0", "2", "0", "1")
    assert t2["sensing_mean"] == "" and t2["p_value"] == ""
    t3 = {r["measure"]: r for r in _csv(tmp_path / "report" / "table3.csv")}
    assert set(t3) == {"fitness", "flat", "step"}
    assert all((r["sensing_n"], r["sensing_diverged"]) == ("0", "1") for r in t3.values())
    assert t3["flat"]["sensing_rho"] == ""
    md = (tmp_path / "report" / "report.md").read_text()
    assert "0 complete runs; 4 diverged" in md and "| worm | n/a | n/a | 0 (1) | n/a | n/a | 0 (2) | n/a |" in md
    assert "fig5.png" in files and "fig6.png" in files and "fig2_even.png" in files


# ---------------------------------------------------------------------------- groups
PAPER = {"sim.timestep_s": 1.4e-4, "sim.n_sim": 10000, "ea.n_gen": 200}
FAST = {"sim.timestep_s": 5e-4, "sim.n_sim": 2800, "ea.n_gen": 200}
CTRL = {
    "sensing": {"controller.cls": "S", "controller.params.hidden_ratio": 0.65},  # differ between controllers:
    "nonsensing": {"controller.cls": "N", "controller.params.amplitude_m": 0.001},
}  # columns, not groups


def test_runs_at_two_timesteps_are_not_averaged(tmp_path):
    fits = {
        "paper": {"sensing": [30.0, 40.0, 50.0], "nonsensing": [10.0, 14.0]},
        "fast": {"sensing": [5.0, 7.0, None], "nonsensing": [100.0, 120.0, 110.0]},
    }  # fast sensing seed 2 diverged
    for preset, sim in (("paper", PAPER), ("fast", FAST)):
        for ctrl, fs in fits[preset].items():
            for s, f in enumerate(fs):  # volatile keys differ run to run: they split nothing
                make_run(
                    tmp_path,
                    "worm",
                    ctrl,
                    "even",
                    s,
                    f,
                    sub=preset,
                    config={**sim, **CTRL[ctrl], "sim.nthread": s + 1, "quiet": s % 2 == 0},
                )
        make_run(
            tmp_path,
            "tripod",
            "sensing",
            "uneven",
            0,
            20.0 if preset == "paper" else 2.0,
            {"flat": 1.0},
            sub=preset,
            config={**sim, **CTRL["sensing"]},
        )
    runs = report.load(tmp_path).runs
    assert report.split_keys(runs) == (["sim.timestep_s", "sim.n_sim"], {})
    gs = report.groups(runs)  # path order: fast/ before paper/
    assert [(g.name, g.keys, len(g.runs)) for g in gs] == [
        ("g1", {"sim.timestep_s": 5e-4, "sim.n_sim": 2800}, 7),
        ("g2", {"sim.timestep_s": 1.4e-4, "sim.n_sim": 10000}, 6),
    ]
    files = report.write_report(tmp_path)
    out = tmp_path / "report"
    assert not (out / "table2.csv").exists() and not (out / "fig5.png").exists() and not (out / "behaviour.csv").exists()
    for name in (
        "table2_g1.csv",
        "table2_g2.md",
        "table3_g1.csv",
        "table3_g2.csv",
        "fig2_even_g1.png",
        "fig2_uneven_g2.svg",
        "fig5_g2.png",
        "fig6_g1.svg",
        "behaviour_g1.csv",
        "groups.csv",
    ):
        assert name in files and (out / name).exists(), name
    for g, preset in (("g1", "fast"), ("g2", "paper")):
        (row,) = _csv(out / f"table2_{g}.csv")
        for ctrl, fs in fits[preset].items():
            kept = [f for f in fs if f is not None]
            assert float(row[f"{ctrl}_mean"]) == pytest.approx(np.mean(kept)), (g, ctrl)
            assert (int(row[f"{ctrl}_n"]), int(row[f"{ctrl}_diverged"])) == (len(kept), len(fs) - len(kept)), (g, ctrl)
        (fit,) = [r for r in _csv(out / f"table3_{g}.csv") if r["measure"] == "fitness"]
        assert float(fit["sensing_mean"]) == (2.0 if preset == "fast" else 20.0) and fit["sensing_n"] == "1"
    curves = {cv.controller: cv for cv in report.fitness_curves(gs[1].runs, "even")}
    np.testing.assert_allclose(curves["nonsensing"].mean[-1], 12.0)  # the figure of one group: its runs only
    assert [r["group"] for r in _csv(out / "groups.csv")] == ["g1", "g2"] and _csv(out / "groups.csv")[0]["sim.timestep_s"] == "0.0005"
    md = (out / "report.md").read_text()
    assert "| group | sim.timestep_s | sim.n_sim | runs | diverged | duplicates |" in md
    assert "| g1 | 0.0005 | 2800 | 7 | 1 | 0 |" in md and "| g2 | 0.00014 | 10000 | 6 | 0 | 0 |" in md
    g1, g2 = md.split("## Group g1: sim.timestep_s=0.0005, sim.n_sim=2800")[1].split("## Group g2: sim.timestep_s=0.00014, sim.n_sim=10000")
    assert "| worm | 110.0 | 10.0 | 3 (0) | 6.0 | 1.4 | 2 (1) |" in g1 and "![Figure 5](fig5_g1.png)" in g1
    assert "| worm | 12.0 | 2.8 | 2 (0) | 40.0 | 10.0 | 3 (0) |" in g2 and "![Figure 2 (even)](fig2_even_g2.png)" in g2
    assert "| even | worm | sensing | 3 | 0 |" in g2 and "| even | worm | sensing | 3 | 1 |" in g1
    assert f"`{tmp_path / 'fast' / 'worm-even-sensing' / 'seed2'}`: fitness (status: diverged) (g1)" in md
    assert "Duplicate seeds" not in md  # the same seeds at two timesteps are different runs


def test_report_md_states_the_budget_its_runs_had(tmp_path):
    paper = {**tables.presets("sim")["paper"], "ea.name": "afpo", "ea.n_pop": 30}
    for ctrl, seeds in (("sensing", 2), ("nonsensing", 1)):
        for s in range(seeds):
            make_run(tmp_path, "worm", ctrl, "even", s, 10.0 + s, config={**paper, "ea.n_gen": 200})
    report.write_report(tmp_path)
    md = (tmp_path / "report" / "report.md").read_text()
    full = "`ea.name=afpo ea.n_pop=30 ea.n_gen=200 sim=paper (sim.timestep_s=0.00014, sim.n_sim=10000)`"
    assert f"\n\nBudget (each run's config.yaml): {full}: 3 runs.\n\n" in md
    make_run(tmp_path, "worm", "sensing", "even", 0, 5.0, config={**paper, "ea.n_gen": 50}, sub="short")  # a shorter run: its own group
    report.write_report(tmp_path)
    md = (tmp_path / "report" / "report.md").read_text()
    assert f"Budgets (each run's config.yaml): {full}: 3 runs; `{full[1:-1].replace('n_gen=200', 'n_gen=50')}`: 1 run." in md


def test_one_group_keeps_todays_file_names(tmp_path):
    for ctrl in ("sensing", "nonsensing"):
        for s in range(2):  # seeds, volatile keys and the controllers' own settings differ: still one group
            extra = {**PAPER, **CTRL[ctrl], "sim.nthread": s, "render.video": bool(s), "record_trajectories": True, "resume": bool(s)}
            make_run(tmp_path, "worm", ctrl, "even", s, 10.0 + s, config=extra)
            make_run(
                tmp_path,
                "worm",
                ctrl,
                "uneven",
                s,
                5.0 + s,
                {"flat": 3.0, "step": 2.0},
                config={**extra, "env.validation": ["flat", "step"]},
            )
    runs = report.load(tmp_path).runs
    assert report.split_keys(runs) == ([], {}) and len(report.groups(runs)) == 1
    files = report.write_report(tmp_path)
    today = set(ONE_GROUP_FILES)
    assert set(files) == today and {p.name for p in (tmp_path / "report").iterdir()} == today
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Groups" not in md and "## Table 2" in md and "| worm | 10.5 | 0.7 | 2 (0) | 10.5 | 0.7 | 2 (0) |" in md


def test_duplicate_seeds_are_counted_once_and_listed(tmp_path):
    first = make_run(tmp_path, "worm", "sensing", "even", 0, 10.0, sub="a")
    again = make_run(tmp_path, "worm", "sensing", "even", 0, 100.0, sub="b")  # same cell, same seed: counted once (the first)
    make_run(tmp_path, "worm", "sensing", "even", 1, 20.0, sub="b")
    make_run(tmp_path, "worm", "nonsensing", "even", 0, 5.0, sub="b")  # same seed, other cell: no duplicate
    (g,) = report.groups(report.load(tmp_path).runs)
    assert [(a.path, b.path) for a, b in g.duplicates] == [(first, again)] and len(g.runs) == 3
    report.write_report(tmp_path)
    (row,) = _csv(tmp_path / "report" / "table2.csv")
    assert (row["sensing_n"], float(row["sensing_mean"]), row["nonsensing_n"]) == ("2", 15.0, "1")
    md = (tmp_path / "report" / "report.md").read_text()
    assert "3 complete runs" in md and "1 duplicate seeds counted once" in md and "| even | worm | sensing | 2 | 0 |" in md
    section = md.split("## Duplicate seeds")[1]
    assert f"- `{again}`: the same as `{first}`" in section and section.count("- `") == 1


def test_a_cell_with_two_controller_frequencies_is_split_and_named(tmp_path):
    for s, f in enumerate([30.0, 40.0]):
        make_run(tmp_path, "worm", "sensing", "even", s, f, sub="f40", config={**CTRL["sensing"], "controller.frequency_hz": 40.0})
        make_run(
            tmp_path, "worm", "nonsensing", "even", s, f / 3, sub="f40", config={**CTRL["nonsensing"], "controller.frequency_hz": 40.0}
        )
    for s, f in enumerate([5.0, 7.0]):  # the same seeds at another frequency: not duplicates, not averaged with 30, 40
        make_run(tmp_path, "worm", "sensing", "even", s, f, sub="f20", config={**CTRL["sensing"], "controller.frequency_hz": 20.0})
    runs = report.load(tmp_path).runs
    assert report.split_keys(runs) == (["controller.frequency_hz"], {"controller.frequency_hz": ["even/worm/sensing"]})
    gs = {g.keys["controller.frequency_hz"]: g for g in report.groups(runs)}
    assert set(gs) == {20.0, 40.0} and not any(g.duplicates for g in gs.values())
    (r40,) = report.table2(gs[40.0].runs)  # both controllers at 40 Hz side by side
    assert (r40.cells["sensing"].mean, r40.cells["sensing"].n, r40.cells["nonsensing"].n) == (35.0, 2, 2) and np.isfinite(r40.p_value)
    (r20,) = report.table2(gs[20.0].runs)
    assert (r20.cells["sensing"].mean, r20.cells["sensing"].n) == (6.0, 2) and list(r20.cells) == ["sensing"]
    report.write_report(tmp_path)
    md = (tmp_path / "report" / "report.md").read_text()
    assert "## Group g1: controller.frequency_hz=20.0" in md and "## Group g2: controller.frequency_hz=40.0" in md
    assert "- `controller.frequency_hz`: within even/worm/sensing" in md and "Duplicate seeds" not in md


def test_morph_and_env_keys_must_agree_within_a_row(tmp_path):
    make_run(tmp_path, "worm", "sensing", "even", 0, 1.0, config={"env.gravity_norm": 9.8})
    make_run(tmp_path, "worm", "nonsensing", "even", 0, 1.0, config={"env.gravity_norm": 5.0})  # one row, two gravities
    make_run(tmp_path, "worm", "sensing", "uneven", 0, 1.0, config={"env.gravity_norm": 5.0, "env.validation": ["flat"]})
    make_run(tmp_path, "biped", "sensing", "even", 0, 1.0, config={"morph.layers": ["#"]})  # differs from worm's row only
    runs = report.load(tmp_path).runs
    assert report.split_keys(runs) == (["env.gravity_norm"], {"env.gravity_norm": ["even/worm"]})
    cells = {
        report.format_value(g.keys["env.gravity_norm"]): sorted((r.env, r.morph, r.controller) for r in g.runs) for g in report.groups(runs)
    }
    assert cells == {
        "9.8": [("even", "worm", "sensing")],
        "5.0": [("even", "worm", "nonsensing"), ("uneven", "worm", "sensing")],
        "(absent)": [("even", "biped", "sensing")],
    }  # a key a run lacks is a value of its own


def test_optimisers_split_a_sweep_and_a_run_recorded_before_ea_name_counts_as_afpo(tmp_path):
    make_run(tmp_path, "worm", "sensing", "even", 0, 10.0, config={"ea.n_pop": 30})  # recorded before ea.name: AFPO
    make_run(tmp_path, "worm", "sensing", "even", 1, 12.0, config={"ea.n_pop": 30, "ea.name": "afpo"})
    make_run(tmp_path, "worm", "sensing", "even", 0, 20.0, config={"ea.n_pop": 30, "ea.name": "cmaes", "ea.sigma0": 0.5}, sub="c")
    runs = report.load(tmp_path).runs
    gs = {g.keys["ea.name"]: sorted(r.seed for r in g.runs) for g in report.groups(runs)}
    assert gs == {"afpo": [0, 1], "cmaes": [0]}  # not "(absent)": the legacy value
    assert {r["ea"] for r in tables.runs_table(runs, tmp_path)} == {"afpo", "cmaes"}


# ---------------------------------------------------------------------------- run folders from someone else
@pytest.mark.robustness
def test_report_refuses_odd_names_from_records(finished_run, tmp_path):
    run = crafted(finished_run, tmp_path / "sweep")
    cfg = (run / records.CONFIG).read_text().replace("name: even", "name: ../../even", 1)
    (run / records.CONFIG).write_text(cfg)
    sw = report.load(tmp_path / "sweep")
    assert not sw.runs and "env.name: '../../even' is not a valid name" in sw.problems[0][1]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (tmp_path / "sweep" / "report").symlink_to(elsewhere)
    assert report.main([str(tmp_path / "sweep")]) == 2
    assert list(elsewhere.iterdir()) == []


@pytest.mark.robustness
@pytest.mark.parametrize(
    "change, message",
    [
        ({"status": "great"}, "field status: 'great' is not complete or diverged"),
        ({"fitness_mm": "far"}, "field fitness_mm: 'far' is not a float | None"),
        ({"validation": {"flat": 3.0}}, "field validation.flat: not a {distance_mm, rho} record"),
        ({"fitness_mm": 1e308}, "field fitness_mm: must be a distance of at most 1e+06 mm or null, got 1e+308"),
        ({"validation": {"flat": {"distance_mm": -1e300, "rho": 1.0}}}, "field validation.flat.distance_mm: must be a distance"),
        ({"validation": {"flat": {"distance_mm": 1.0, "rho": "x"}}}, "field validation.flat.rho: must be a ratio or null"),
        ({"age": -1}, "field age: must be an integer from 0 to 1e+15, got -1"),
        ({"evaluations": 10**20}, "field evaluations: must be an integer from 0 to 1e+15"),
        ({"wall_s": -5.0}, "field wall_s: must be seconds from 0 to 1e+15, got -5.0"),
    ],
)
def test_a_crafted_result_record_is_listed_not_used(finished_run, tmp_path, change, message):
    run = crafted(finished_run, tmp_path / "sweep")
    result = records.read_json(run / records.RESULT)
    result.update(change)
    records.write_json(run / records.RESULT, result)
    sw = report.load(tmp_path / "sweep")
    assert not sw.runs and message in sw.problems[0][1] and str(run / records.RESULT) in sw.problems[0][1]


def test_help_gives_the_two_rules_of_runs_py(capsys):
    with pytest.raises(SystemExit) as e:
        report.main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    rules = report.runs.__doc__.partition("\n\n")[2]  # the docstring after its first line: written once, there
    assert rules.startswith("Diverged runs") and "\nGroups: runs" in rules and rules in out
    assert "* table2.md / table2.csv" in out and "With one group the files are those above." in out


@pytest.mark.robustness
def test_bad_records_are_listed_and_no_resolver_runs_on_them(tmp_path, monkeypatch):
    """A YAML typo, a !!python tag, an interpolation of the reader's environment and a trajectory
    bomb each spoil one run: the report lists it, reports the others and leaks nothing."""
    monkeypatch.setenv("VSR_MJ_SECRET", "hunter2")
    for s in range(3):
        for ctrl in ("nonsensing", "sensing"):
            make_run(tmp_path, "worm", ctrl, "even", s, 10.0 + s)
    bad = {
        make_run(tmp_path, "biped", "sensing", "even", 0, 5.0): lambda d: (d / records.CONFIG).write_text("morph: {name: biped\n"),
        make_run(tmp_path, "biped", "sensing", "even", 1, 5.0): lambda d: (d / records.CONFIG).write_text(
            "morph: {name: biped}\nseed: !!python/object/apply:os.getpid []\n"
        ),
        make_run(tmp_path, "biped", "sensing", "even", 2, 5.0): lambda d: (d / records.CONFIG).write_text(
            (d / records.CONFIG).read_text().replace("name: even", "name: ${oc.env:VSR_MJ_SECRET}")
        ),
    }
    for d, spoil in bad.items():
        spoil(d)
    files = report.write_report(tmp_path)
    md = files["report.md"].read_text()
    assert "6 complete runs" in md and "| even | worm |" in md
    for d, why in zip(bad, ("not valid YAML", "a YAML tag", "env.name is an interpolation")):
        line = next(x for x in md.splitlines() if str(d.relative_to(tmp_path)) in x)
        assert why in line, line
    assert not any("hunter2" in p.read_text(errors="replace") for p in (tmp_path / "report").iterdir() if p.suffix in (".md", ".csv"))
