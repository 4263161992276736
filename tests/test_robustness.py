"""The robustness card: perturbations from the config's own values, the verdict's thresholds, a real
card whose nominal distance is the plain evaluation's bit for bit, the cache beside a run's records,
and the command's one-line refusals."""

import json
import math
import shutil

import numpy as np
import pytest
from conftest import ROOT, cli, compose_main

from vsr_mj.evaluation import perturbations
from vsr_mj.evaluation.build import build
from vsr_mj.report import robustness as report_robustness
from vsr_mj.system import records
from vsr_mj.views import robustness

TINY = ["experiment=smoke", "sim.n_sim=200", "morph=worm", "controller=nonsensing"]
# A worm's evolved nonsensing best (docs/data/paper.csv, seed 0), here on 200 steps.
THETA = [
    0.011,
    4.345225984315682,
    0.009000000000000001,
    4.346360035699389,
    0.009000000000000001,
    4.139651273920295,
    0.011,
    1.4045629637032309,
]


def test_perturbations_are_computed_from_the_configs_own_values():
    cfg = compose_main([*TINY, "physics.static_friction=0.7", "physics.dynamic_friction=0.3", "sim.timestep_s=1e-4"])
    got = perturbations.overrides(cfg, uses_sensing=False)
    assert list(got) == [n for n in perturbations.PERTURBATIONS if n != "sensor-noise"]  # a blind controller reads nothing
    assert got["friction+20%"] == [f"physics.static_friction={0.7 * 1.2!r}", f"physics.dynamic_friction={0.3 * 1.2!r}"]
    assert got["friction-20%"] == [f"physics.static_friction={0.7 * 0.8!r}", f"physics.dynamic_friction={0.3 * 0.8!r}"]
    assert got["dt/2"] == [f"sim.timestep_s={1e-4 * 0.5!r}", "sim.n_sim=400"]  # the same simulated time
    assert got["mass+10%"] == [f"physics.density_kg_m3={1e6 * 1.1!r}"]
    assert got["command-late"] == ["sim.command_delay=1"]
    assert perturbations.overrides(cfg, uses_sensing=True)["sensor-noise"] == ["sim.sensor_noise=0.05"]


@pytest.mark.parametrize(
    "dt2, others, want",
    [
        (0.9, [0.6, 1.3, 0.5], "robust"),
        (0.9, [0.6, 0.49], "fragile"),
        (0.3, [0.9], "fragile"),
        (0.24, [0.9, 1.0], "artefact"),
        (-0.5, [0.9], "artefact"),
        (1.0, [-0.1], "fragile"),  # a perturbation reverses the gait: not robust, and dt/2 holds
        (math.nan, [1.0], "artefact"),
        (1.0, [math.nan], "fragile"),
    ],
)
def test_verdict_thresholds(dt2, others, want):
    ratios = {"dt/2": dt2, **{f"p{i}": r for i, r in enumerate(others)}}
    word, smallest, got_dt2 = robustness.verdict(ratios)
    assert word == want
    assert got_dt2 is dt2 or got_dt2 == dt2
    finite = [r for r in ratios.values() if math.isfinite(r)]
    assert smallest == min(finite) or (len(finite) < len(ratios) and not math.isfinite(smallest))


def test_frequency_is_the_peak_of_the_commanded_sides():
    dt = 1e-3
    t = np.arange(1000) * dt
    sides = 0.01 + 0.001 * np.stack([np.sin(2 * np.pi * 40 * t), np.sin(2 * np.pi * 40 * t + 1), np.full_like(t, 0.0)], axis=1)
    assert robustness.frequency_hz(sides, dt) == pytest.approx(40.0)
    sides[600:] = np.nan  # diverged: the spectrum of the finite steps
    assert robustness.frequency_hz(sides, dt) == pytest.approx(40.0, abs=1 / 0.6)


def test_contact_share_counts_bottoms_within_the_tolerance():
    s0 = 0.01
    centres = np.zeros((3, 2, 3))
    centres[:, 0, 2] = 0.5 * s0 + 0.04 * s0  # within 0.05 s0: in contact
    centres[:, 1, 2] = 0.5 * s0 + 0.2 * s0  # lifted
    assert robustness.contact_share(centres, np.full((2, 2), s0), s0) == 0.5


def test_a_real_card_nominal_is_the_plain_evaluation_bit_for_bit():
    cfg = compose_main(TINY)
    parts = build(cfg, capacity=2, nthread=1)
    theta = np.array([THETA, THETA])
    theta[1, 1::2] += 1.0  # another gait: the phases shifted
    plain = parts.evaluator.evaluate(theta, parts.gravity[parts.evolution]).fitness_mm
    got = robustness.card_many(cfg, theta, nthread=1)
    assert [c["nominal_mm"] for c in got] == plain.tolist()
    c = robustness.card(TINY, THETA, nthread=1)
    assert c["nominal_mm"] == plain[0]
    assert list(c["distance_mm"]) == perturbations.names(uses_sensing=False)
    sensing = robustness.card(["experiment=smoke", "sim.n_sim=200", "morph=worm", "controller=sensing"], np.zeros(58), nthread=1)
    assert list(sensing["distance_mm"]) == list(perturbations.PERTURBATIONS)  # sensor noise too
    assert all(math.isfinite(d) for d in c["distance_mm"].values())
    assert c["ratio"]["dt/2"] == c["distance_mm"]["dt/2"] / c["nominal_mm"]
    assert c["verdict"] in ("robust", "fragile", "artefact")
    assert c["frequency_hz"] > 0 and 0 <= c["contact_share"] <= 1


def test_a_run_card_is_cached_beside_the_records_and_reused(finished_run, tmp_path, monkeypatch):
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    first = robustness.run_card(run)
    assert first["nominal_mm"] == records.read_json(run / records.BEST)["fitness_mm"]
    assert (run / robustness.CACHE).is_file()
    assert all((run / n).read_bytes() == b for n, b in before.items())  # no record file touched

    def refuse(*a, **k):
        raise AssertionError("re-simulated despite the cache")

    monkeypatch.setattr(robustness, "card_many", refuse)
    again = robustness.run_card(run)
    assert again["verdict"] == first["verdict"] and again["distance_mm"] == first["distance_mm"]
    res = cli("vsr_mj.views.robustness", str(run), "--out", str(tmp_path / "cards.csv"))
    assert res.returncode == 0, res.stderr
    assert res.stdout.count("\n") == 1 and first["verdict"] in res.stdout
    text = (tmp_path / "cards.csv").read_text().splitlines()
    assert text[0].split(",") == robustness.COLUMNS and len(text) == 2


def test_a_users_controller_is_carded_only_where_allowed_and_the_report_takes_the_same_flag(finished_run, tmp_path, monkeypatch):
    import sys

    from conftest import crafted

    cls = "users_card_ctrl.Mine"
    (tmp_path / "users_card_ctrl.py").write_text("from vsr_mj.controllers.nonsensing import NonSensing as Mine\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    run = crafted(finished_run, tmp_path / "sweep", **{"config.controller.cls": cls, "cls": cls})
    res = cli("vsr_mj.views.robustness", str(run))
    assert res.returncode == 2 and f"--allow-controller {cls} (render, report, views.robustness)" in res.stderr, res.stderr
    assert "users_card_ctrl" not in sys.modules and not (run / robustness.CACHE).exists()  # not imported, nothing written
    res = cli("vsr_mj.report", str(tmp_path / "sweep"), "--jobs", "1", "--allow-controller", cls)
    assert res.returncode == 0 and "no robustness card" not in res.stderr, res.stderr
    assert records.read_json(run / robustness.CACHE)["card"]["nominal_mm"] == records.read_json(run / records.BEST)["fitness_mm"]
    assert (tmp_path / "sweep" / "report" / "robustness.csv").is_file()


def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "cards.csv"
    res = cli("vsr_mj.views.robustness", "--data", str(tmp_path / "none.csv"), "--out", str(out))
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "none.csv" in res.stderr
    bad = tmp_path / "bad.csv"
    bad.write_text("morph,seed\nworm,0\n")
    res = cli("vsr_mj.views.robustness", "--data", str(bad), "--out", str(out))
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "bad.csv" in res.stderr
    run = tmp_path / "run"
    run.mkdir()
    (run / records.BEST).write_text(json.dumps({"theta": [1.0]}))
    res = cli("vsr_mj.views.robustness", str(run), "--out", str(out))
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "best.json" in res.stderr
    assert not out.exists() and not (run / robustness.CACHE).exists()


def test_rows_of_any_data_file_with_overrides_and_a_warning_where_the_nominal_is_not_the_record(finished_run, tmp_path):
    best = records.read_json(finished_run / records.BEST)
    rows = tmp_path / "rows.csv"
    head = "run,morph,controller,env,physics,seed,fitness_mm,theta\n"
    theta = json.dumps(best["theta"]).replace('"', "")
    rows.write_text(head + f'a,worm,nonsensing,even,voxelyze,0,{best["fitness_mm"]!r},"{theta}"\n')
    out = tmp_path / "cards.csv"
    res = cli("vsr_mj.views.robustness", "--data", str(rows), "--set", "experiment=smoke", "--out", str(out))
    assert res.returncode == 0 and "warning" not in res.stderr, res.stderr  # the smoke run's best, under its own config
    rows.write_text(head + f'a,worm,nonsensing,even,voxelyze,0,{best["fitness_mm"] + 1.0!r},"{theta}"\n')
    res = cli("vsr_mj.views.robustness", "--data", str(rows), "--set", "experiment=smoke", "--out", str(out))
    assert res.returncode == 0 and "1 of 1 nominal distances differ" in res.stderr, res.stderr
    res = cli("vsr_mj.views.robustness", str(finished_run), "--set", "experiment=smoke")
    assert res.returncode == 2 and "--set goes with --data" in res.stderr


def test_the_docs_robustness_text_is_what_the_data_gives():
    assert report_robustness.main(["--check"]) == 0


def test_a_stale_doc_exits_1_and_a_foreign_card_file_2(tmp_path):
    docs, data = tmp_path / "docs", tmp_path / "data"
    docs.mkdir()
    data.mkdir()
    for name in ("robustness.md", "reproduction.md"):
        shutil.copy(ROOT / "docs" / name, docs / name)
    for f in (ROOT / "docs" / "data").glob("*.csv"):
        shutil.copy(f, data / f.name)
    args = ["--check", "--data", str(data), "--docs", str(docs)]
    assert report_robustness.main(args) == 0
    cards = data / report_robustness.FILES["cards"]
    text = cards.read_text()
    cards.write_text(text.replace(",robust,", ",fragile,", 1))  # one verdict less: the counts change
    assert report_robustness.main(args) == 1
    assert report_robustness.main(args[1:]) == 0 and report_robustness.main(args) == 0  # regenerated, then current
    assert "fragile" in (docs / "robustness.md").read_text()
    cards.write_text("morph,seed\nworm,0\n")
    assert report_robustness.main(args) == 2
