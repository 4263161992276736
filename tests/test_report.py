"""The report: tables against direct computations, descriptors, MDS, real and broken sweeps."""

import math

import numpy as np
import pytest
from scipy import stats

from vsr_mj import records, report

from conftest import run_cli


def make_run(root, morph, ctrl, env, seed, fitness, validation=None, n_sim=100, gens=3):
    d = root / f"{morph}-{env}-{ctrl}" / f"seed{seed}"
    d.mkdir(parents=True)
    (d / records.CONFIG).write_text(
        f"morph:\n  name: {morph}\ncontroller:\n  name: {ctrl}\nenv:\n  name: {env}\nseed: {seed}\n"
    )
    val = {k: {"distance_mm": v, "rho": v / fitness} for k, v in (validation or {}).items()}
    records.write_json(d / records.RESULT, {"status": "complete", "fitness_mm": fitness, "validation": val})
    hist = [dict(generation=g, evaluations=g, simulations=g, best_fitness_mm=fitness * (g + 1) / gens, best_age=0,
                 median_fitness_mm=0.0, front_size=1, diverged=0, wall_s=0.0) for g in range(gens)]
    records.write_csv(d / records.HISTORY, records.HISTORY_COLUMNS, hist)
    t = np.arange(n_sim + 1)
    com = np.stack([fitness * 1e-3 * t / n_sim, 0 * t, 0.005 + 1e-4 * np.sin(2 * np.pi * (3 + seed) * t / n_sim)], axis=1)
    trajs = {"com_flat" if env == "even" else "com_uneven": com}
    for k in validation or {}:
        trajs[f"com_{k}"] = com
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
    unev = {"nonsensing": [(20.0, {"flat": 22.0, "step": 18.0, "sin": 15.0}), (24.0, {"flat": 20.0, "step": 25.0, "sin": 10.0})],
            "sensing": [(40.0, {"flat": 60.0, "step": 44.0, "sin": 30.0}), (50.0, {"flat": 55.0, "step": 70.0, "sin": 20.0}),
                        (45.0, {"flat": 45.0, "step": 50.0, "sin": 40.0})]}
    for ctrl, runs in unev.items():
        for s, (f, v) in enumerate(runs):
            make_run(tmp_path, "tripod", ctrl, "uneven", s, f, v)
    return tmp_path, unev


def test_table2_equals_direct_computation(synthetic):
    root, _ = synthetic
    rows = {r["morph"]: r for r in report.table2(report.load(root).runs)}
    w = rows["worm"]
    ns, se = EVEN["worm"]["nonsensing"], EVEN["worm"]["sensing"]
    assert w["nonsensing_mean"] == pytest.approx(np.mean(ns)) and w["nonsensing_sd"] == pytest.approx(np.std(ns, ddof=1))
    assert w["sensing_mean"] == pytest.approx(np.mean(se)) and w["sensing_n"] == 4
    assert w["p_value"] == pytest.approx(stats.mannwhitneyu(ns, se, alternative="two-sided").pvalue)
    b = rows["biped"]
    assert b["sensing_n"] == 1 and math.isnan(b["sensing_sd"]) and math.isnan(b["p_value"])
    md = report.table2_markdown(list(rows.values()))
    assert "| biped | 5.5 | 0.7 | 2 | 7.0 | n/a | 1 | n/a |" in md


def test_table3_rho_and_p_values(synthetic):
    root, unev = synthetic
    rows = {(r["measure"], r["morph"]): r for r in report.table3(report.load(root).runs)}
    for sc in ("flat", "step", "sin"):
        r = rows[(sc, "tripod")]
        for ctrl, runs in unev.items():
            d = [v[sc] for _, v in runs]
            f = [fit for fit, _ in runs]
            assert r[f"{ctrl}_mean"] == pytest.approx(np.mean(d))
            assert r[f"{ctrl}_rho"] == pytest.approx(np.mean(d) / np.mean(f))
        a = [v[sc] for _, v in unev["nonsensing"]]
        b = [v[sc] for _, v in unev["sensing"]]
        assert r["p_value"] == pytest.approx(stats.mannwhitneyu(a, b, alternative="two-sided").pvalue)
    import csv

    report.write_table_csv(root / "t3.csv", list(rows.values()))
    got = {(r["measure"], r["morph"]): r for r in csv.DictReader(open(root / "t3.csv"))}
    assert float(got[("sin", "tripod")]["sensing_rho"]) == pytest.approx(rows[("sin", "tripod")]["sensing_rho"])
    assert got[("fitness", "tripod")]["sensing_rho"] == ""  # fitness rows have no rho
    fit = rows[("fitness", "tripod")]
    assert fit["sensing_mean"] == pytest.approx(45.0) and fit["nonsensing_sd"] == pytest.approx(np.std([20, 24], ddof=1))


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


def test_report_writes_every_file_and_lists_broken_runs(synthetic):
    root, _ = synthetic
    broken = root / "worm-even-sensing" / "seed9"
    broken.mkdir()
    (broken / records.CONFIG).write_text("morph: {name: worm}\n")
    records.write_json(broken / records.CHECKPOINT, {"generation": 7})
    bad = make_run(root, "worm", "sensing", "even", 8, 1.0)
    (bad / records.RESULT).write_text("{ not json")
    files = report.write_report(root)
    for name in ("table2.md", "table2.csv", "table3.md", "table3.csv", "fig2_even.png", "fig2_even.svg", "fig2_uneven.png",
                 "fig5.png", "fig5.svg", "fig6.png", "fig6.svg", "behaviour.csv", "report.md"):
        assert (root / "report" / name).exists(), name
    md = (root / "report" / "report.md").read_text()
    assert "seed9" in md and "checkpoint after generation 7" in md and "seed8" in md and "failed to read" in md
    assert "| even | worm | sensing | 4 |" in md  # the run counts
    assert files["report.md"] == root / "report" / "report.md"


def test_report_on_a_real_smoke_sweep(tmp_path):
    sweep = tmp_path / "sweep"
    res = run_cli("vsr_mj.main", "-m", "experiment=smoke", "controller=sensing,nonsensing", "seed=0,1",
                  f"hydra.sweep.dir={sweep}", "hydra/launcher=joblib")
    assert res.returncode == 0, res.stderr
    out = tmp_path / "rep"
    res = run_cli("vsr_mj.report", str(sweep), "--out", str(out))
    assert res.returncode == 0, res.stderr
    for name in ("table2.md", "table3.md", "fig2_even.png", "fig5.png", "behaviour.csv", "report.md"):
        assert (out / name).exists(), name
    md = (out / "report.md").read_text()
    assert "4 complete runs" in md and "| even | worm | nonsensing | 2 |" in md and "| even | worm | sensing | 2 |" in md
    res = run_cli("vsr_mj.report", str(tmp_path / "nowhere"))
    assert res.returncode == 2 and "no such folder" in res.stderr
