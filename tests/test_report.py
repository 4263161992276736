"""The report: tables against direct computations, descriptors, MDS, real and broken sweeps."""

import math

import numpy as np
import pytest
from scipy import stats

from vsr_mj import records, report

from conftest import run_cli


def make_run(root, morph, ctrl, env, seed, fitness, validation=None, n_sim=100, gens=3, status=None, nan_traj=(), history=None):
    """A finished run folder. fitness (or a validation distance) None: diverged there, status "diverged" and that
    trajectory NaN after step n_sim // 2, as are the trajectories of the scenarios in `nan_traj`; `history`: the
    best_fitness_mm per generation."""
    d = root / f"{morph}-{env}-{ctrl}" / f"seed{seed}"
    d.mkdir(parents=True)
    evo = "flat" if env == "even" else "uneven"
    (d / records.CONFIG).write_text(
        f"morph:\n  name: {morph}\ncontroller:\n  name: {ctrl}\nenv:\n  name: {env}\n  evolution: {evo}\nseed: {seed}\n"
    )
    val = {k: {"distance_mm": v, "rho": None if v is None or fitness is None else v / fitness} for k, v in (validation or {}).items()}
    status = status or ("diverged" if fitness is None else "complete")
    records.write_json(d / records.RESULT, {"status": status, "fitness_mm": fitness, "validation": val})
    best = history or [-math.inf if fitness is None else fitness * (g + 1) / gens for g in range(gens)]
    hist = [dict(generation=g, evaluations=g, simulations=g, best_fitness_mm=b, best_age=0,
                 median_fitness_mm=0.0 if math.isfinite(b) else -math.inf, front_size=1, diverged=0, wall_s=0.0) for g, b in enumerate(best)]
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
    assert "| biped | 5.5 | 0.7 | 2 (0) | 7.0 | n/a | 1 (0) | n/a |" in md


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
    expected3 = {("fitness", "nonsensing"): (2, 2), ("fitness", "sensing"): (3, 0), ("flat", "nonsensing"): (3, 1),
                 ("flat", "sensing"): (3, 0), ("step", "nonsensing"): (1, 3), ("step", "sensing"): (2, 1),
                 ("sin", "nonsensing"): (2, 2), ("sin", "sensing"): (2, 1)}
    return tmp_path, expected2, expected3


def _csv(path):
    import csv

    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_outcome_is_the_one_rule(divergent):
    root, _, _ = divergent
    runs = {(r.morph, r.controller, r.seed): r for r in report.load(root).runs}
    assert report.outcome(runs[("worm", "sensing", 0)]) == 30.0
    for key in [("worm", "nonsensing", 3), ("worm", "sensing", 2), ("worm", "sensing", 3)]:
        assert math.isnan(report.outcome(runs[key])), key
    r = runs[("tripod", "sensing", 2)]
    assert report.outcome(r, "flat") == 45.0 and math.isnan(report.outcome(r, "step"))  # NaN trajectory, finite distance
    assert report.outcome(r, "nowhere") is None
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
    t2 = {r["morph"]: r for r in report.table2(runs)}
    t3 = {(r["measure"], r["morph"]): r for r in report.table3(runs)}
    curves = {(cv["morph"], cv["controller"]): cv for cv in report.fitness_curves(runs, "even")}
    assert {k: (cv["n"], cv["diverged"]) for k, cv in curves.items()} == expected2
    for (morph, c), cv in curves.items():
        assert (cv["n"], cv["diverged"]) == (t2[morph][f"{c}_n"], t2[morph][f"{c}_diverged"])
    ws = curves[("worm", "sensing")]  # seeds 0 (10, 20, 30) and 1 (-inf, -inf, 40)
    np.testing.assert_allclose(ws["mean"], [10.0, 20.0, 35.0])
    np.testing.assert_allclose(ws["sd"], [0.0, 0.0, np.std([30, 40], ddof=1)])
    up = {cv["controller"]: cv for cv in report.fitness_curves(runs, "uneven")}
    assert (up["nonsensing"]["n"], up["nonsensing"]["diverged"]) == expected3[("fitness", "nonsensing")]
    even = report.behaviour_panels(runs, "even", lambda rs: ["fitness"])
    uneven = report.behaviour_panels(runs, "uneven", lambda rs: ["flat", "step", "sin"])
    assert {(p["morph"], p["scenario"]) for p in even} == {("worm", "flat"), ("biped", "flat")}
    assert len(uneven) == 3
    for p in even + uneven:
        row = t2[p["morph"]] if p in even else t3[(p["measure"], p["morph"])]
        for c in ("nonsensing", "sensing"):
            assert p["spread"][f"{c}_diverged"] == row[f"{c}_diverged"], (p["morph"], p["measure"], c)
            assert p["spread"][f"{c}_n"] == row[f"{c}_n"] == p["labels"].count(c), (p["morph"], p["measure"], c)
        assert p["xy"].shape == (len(p["labels"]), 2) and np.isfinite(p["xy"]).all()
    bio = next(p for p in even if p["morph"] == "biped")
    assert bio["labels"] == [] and math.isnan(bio["spread"]["between_centres"])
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
