"""Every script of `benchmarks/` runs end to end with tiny arguments, and prints what it documents.

The full runs take minutes to hours; these calls of each script's `main(argv)` shrink the work
(fewer morphologies, steps, rows, repetitions) so that none of the scripts rots unnoticed.
"""

from __future__ import annotations

import csv
import logging
import math
import re

import pytest
from conftest import cli

from vsr_mj.report.tables import write_rows_csv

pytestmark = pytest.mark.slow


def table(text: str) -> list[list[str]]:
    """The body rows of the Markdown tables in `text` (header and separator rows left out), as cells."""
    rows, header = [], True
    for line in text.splitlines():
        if not line.startswith("|"):
            header = True
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if set(line) <= set("|-"):
            header = False
        elif not header:
            rows.append(cells)
    return rows


def number(cell: str) -> float:
    """The leading number of a table cell, e.g. 12.5 of '12.5 k' or '1.34 ms'."""
    m = re.match(r"-?\d+(\.\d+)?([eE][-+]?\d+)?", cell)
    assert m, f"no number in {cell!r}"
    return float(m.group())


def span(cell: str) -> tuple[float, float]:
    """(low, high) of a parity_levers range cell: '0.76–1.07', '-0.50–1.00', '100%' or '0.98'."""
    parts = re.findall(r"-?\d+(?:\.\d+)?", cell)
    assert parts, f"no number in {cell!r}"
    return float(parts[0]), float(parts[-1])


def test_evaluate(capsys):
    from benchmarks import evaluate

    evaluate.main(
        ["--pop", "2", "--sim", "fast", "--morph", "worm", "--controller", "nonsensing", "sensing", "--repeat", "1", "--nthread", "1"]
    )
    speed, profile = capsys.readouterr().out.split("data.timer")
    rows = table(speed)
    assert [(r[0], r[1], r[3]) for r in rows] == [("fast", "worm", "nonsensing"), ("fast", "worm", "sensing")]
    for r in rows:
        assert r[2] == "4"  # voxels
        ms, evals_s, us_voxel = number(r[4]), number(r[6]), number(r[8])
        assert ms > 0 and evals_s > 0 and us_voxel > 0
        assert number(r[5]) == pytest.approx(ms / evaluate.VOXELYZE_WORM_MS, abs=0.06)  # x Voxelyze
        assert r[9] == "compiled"  # the whole evaluation in compiled code: no Batch call to time
    steps = table(profile)  # one row per sim x morph
    assert [r[:2] for r in steps] == [["fast", "worm"]]
    us = [number(c) for c in steps[0][2:]]
    assert len(us) == 8 and us[0] > 0 and all(u >= 0 for u in us)
    evaluate.main(
        [
            "sim.compiled=false",
            "--pop",
            "2",
            "--sim",
            "fast",
            "--morph",
            "worm",
            "--controller",
            "nonsensing",
            "--repeat",
            "1",
            "--nthread",
            "1",
        ]
    )
    stepwise = table(capsys.readouterr().out.split("data.timer")[0])
    assert 0 <= number(stepwise[0][9]) <= 100  # outside MuJoCo, % of the stepwise path


def test_parity(tmp_path, capsys):
    from benchmarks import parity

    out = tmp_path / "parity.csv"
    summary = parity.main(["sim.n_sim=1000", "--morph", "worm", "biped", "--kind", "random_s0", "--limit", "3", "--out", str(out)])
    printed = table(capsys.readouterr().out)
    assert [r[:2] for r in printed] == [["worm", "random_s0"], ["biped", "random_s0"]]
    with open(out, newline="") as f:
        reader = csv.DictReader(f)
        assert reader.fieldnames == parity.COLUMNS
        rows = list(reader)
    assert [(r["morph"], r["kind"], r["n"]) for r in rows] == [("worm", "random_s0", "3"), ("biped", "random_s0", "3")]
    for s in summary:
        assert math.isfinite(s["ratio"]) and s["ratio"] > 0
        assert 0 <= s["same_sign"] <= 1


def test_parity_levers(capsys):
    from benchmarks import parity_levers

    parity_levers.main(["--only", "physical", "--morph", "worm", "--limit", "3", "--steps", "200", "--repeat", "1"])
    out = capsys.readouterr().out
    rows = table(out)
    assert [r[:3] for r in rows] == [["physical", "open_loop_damping_on_length.csv", "worm"]]
    ratio, spearman, same_sign = span(rows[0][3]), span(rows[0][4]), span(rows[0][5])
    assert all(math.isfinite(v) for v in (*ratio, *spearman)) and 0 < ratio[0] <= ratio[1]
    assert -1 <= spearman[0] <= spearman[1] <= 1 and 0 <= same_sign[0] <= same_sign[1] <= 100
    assert number(rows[0][7]) > 0  # µs / step
    assert "- physical: " in out


def test_levers(capsys):
    from benchmarks import levers

    levers.main(["--morph", "worm", "--variant", "base", "sphere", "--steps", "100"])
    lines = capsys.readouterr().out.splitlines()
    assert [line.split(":")[0] for line in lines] == ["worm rest", "worm moving"]
    for line in lines:
        cells = dict(re.findall(r"(\S+) (\d+\.\d)", line.split(": ", 1)[1]))
        assert list(cells) == ["base", "sphere"]
        assert all(float(v) > 0 for v in cells.values())


def test_model(capsys):
    from benchmarks import model

    model.main(["--morph", "worm", "tripod", "--steps", "300", "--repeat", "1"])
    model.main(["bond_layout=x8", "--morph", "worm", "--steps", "300", "--repeat", "1"])
    out = capsys.readouterr().out
    assert "physics overrides: bond_layout=x8" in out
    assert "| 0.042 s sim, ms |" in out  # 300 steps of 0.14 ms
    rows = table(out)
    assert [r[0] for r in rows] == ["worm", "tripod", "worm"]
    (worm, tripod, worm_x8) = rows
    assert int(worm[1]) == 5 and int(tripod[1]) == 9  # the voxels and the world
    assert int(worm[2]) == int(tripod[2]) == 0 and int(worm_x8[2]) == 3 * 8  # kernel bonds (the default): no tendons
    for r in rows:
        assert int(r[3]) == 0  # no actuators
        err_up, err_down = (float(x) for x in r[5].split("/"))
        assert 0 <= float(r[4]) < 0.5 and 0 <= err_up < 0.5 and 0 <= err_down < 0.5
        assert number(r[6]) >= 0


def test_one_tree(capsys):
    from benchmarks import one_tree

    one_tree.main(["--morph", "worm", "--dt", "5.0"])
    rows = table(capsys.readouterr().out)
    assert [r[:2] for r in rows] == [
        ["worm", "free bodies, euler"],
        ["worm", "free bodies, implicitfast"],
        ["worm", "one tree, implicitfast"],
    ]
    by_variant = {r[1]: r for r in rows}
    # free fall is g exactly for euler's free bodies and the one-tree model (the docstring's check)
    assert float(by_variant["free bodies, euler"][2]) == pytest.approx(9.8, abs=1e-3)
    assert float(by_variant["one tree, implicitfast"][2]) == pytest.approx(9.8, abs=1e-3)
    for r in rows:
        assert number(r[3]) > 0  # linear limit, ms
        us, bad = (float(x) for x in r[4].split(","))
        assert us > 0 and 0 <= bad <= 31


def test_stability(capsys):
    from benchmarks import stability

    before = logging.root.manager.disable
    stability.main(["--morph", "worm", "--dt", "1.0", "--pop", "2"])
    assert logging.root.manager.disable == before  # the script silences divergence warnings only while it runs
    out = capsys.readouterr().out
    rows = table(out)
    assert [r[0] for r in rows] == ["worm"]
    nd, total = (int(x) for x in rows[0][1].split("/"))
    assert total == 4 and 0 <= nd <= 4
    assert rows[0][2] == ("1.0 ms" if nd == 0 else "- ms")
    damped, undamped, us = number(rows[0][3]), number(rows[0][4]), number(rows[0][5])
    assert 0 < damped <= undamped and us > 0
    assert re.search(r"needs \d+ steps, i\.e\. dt >= \d+\.\d\d ms", out)


def test_stability_times_the_start_of_run_check_at_one_blas_thread_and_at_one_per_core(capsys):
    from benchmarks import stability
    from vsr_mj.system.cores import usable_cores

    stability.main(["--check-cost", "worm", "--repeat", "1"])
    out = capsys.readouterr().out
    assert "largest stable" not in out  # the check's cost alone
    rows = table(out)
    threads = sorted({1, usable_cores()})
    assert [(r[0], r[2], int(r[3])) for r in rows] == [
        ("worm", m, n) for m in ("idle", f"beside {usable_cores()} busy processes") for n in threads
    ]
    assert all(number(r[4]) > 0 and number(r[5]) > 0 for r in rows)


def test_convergence(capsys):
    from benchmarks import convergence

    convergence.main(
        [
            "--morph",
            "worm",
            "--controller",
            "nonsensing",
            "--random",
            "3",
            "--evolved",
            "2",
            "--gens",
            "1",
            "--pop",
            "2",
            "--fast",
            "sim=fast,sim.n_sim=200",
            "--paper",
            "sim.n_sim=300",
        ]
    )
    out = capsys.readouterr().out
    assert "(paper: sim.n_sim=300)" in out
    rows = table(out)
    assert [r[:3] for r in rows] == [["worm", "nonsensing", "random"], ["worm", "nonsensing", "evolved"]]
    for r in rows:
        assert math.isfinite(float(r[3])) and float(r[4]) >= 0 and float(r[6]) >= 0
    assert float(rows[0][7]) == pytest.approx(1.0, abs=0.01)  # 1e-7 of g barely moves 28 ms of distance ranks
    assert float(rows[1][9]) >= 0  # the spread of the evolved bests


def test_render(tmp_path, capsys, needs_gl):
    from benchmarks import render

    run = tmp_path / "run"
    done = cli("vsr_mj.main", "experiment=smoke", f"hydra.run.dir={run}")
    assert done.returncode == 0, done.stderr
    render.main([str(run), "--width", "64", "--height", "48", "--frames", "3"])
    m = re.search(r"MUJOCO_GL=\w+: (\d+\.\d) frames/s at 64x48", capsys.readouterr().out)
    assert m and float(m.group(1)) > 0


def test_step_cost(capsys):
    from benchmarks import step_cost

    rows = step_cost.main(["--morph", "worm", "--steps", "200", "--repeat", "1"])
    assert [r["variant"] for r in rows] == list(step_cost.VARIANTS)
    by = {r["variant"]: r for r in rows}
    # worm: 3 bonds of 17 tendons (beam) or 8 (x8); springs as built, one actuator per tendon otherwise
    assert (by["beam"]["ntendon"], by["beam"]["nu"]) == (51, 0)
    assert (by["actuators"]["ntendon"], by["actuators"]["nu"]) == (51, 51)
    assert (by["beam13"]["ntendon"], by["x8"]["ntendon"], by["kernel"]["ntendon"], by["no bonds"]["ntendon"]) == (39, 24, 0, 0)
    assert all(r["us_step"] > 0 and r["pos_kinematics"] > 0 for r in rows)
    assert by["no bonds"]["us_bond"] == 0.0 and math.isfinite(
        by["kernel"]["us_bond"]
    )  # over the no-bond floor (a time: its sign is the machine's)
    assert len(table(capsys.readouterr().out)) == 6


def test_gym_env(capsys):
    pytest.importorskip("gymnasium")
    from benchmarks import gym_env

    rows = gym_env.main(["--morph", "worm", "--sim", "fast", "--pop", "4", "--steps", "100", "--repeat", "1"])
    assert [r["runner"] for r in rows] == ["evaluator", "vector env, repeat 1", "vector env, repeat 10"]
    assert rows[0]["x"] == 1.0 and all(r["steps_s"] > 0 and r["us"] > 0 for r in rows)
    assert len(table(capsys.readouterr().out)) == 3


def test_step_cost_actuators_are_the_same_robot():
    """Driven by actuators at the springs' rest lengths, the robot moves exactly as with springs."""
    import mujoco
    import numpy as np

    from benchmarks import step_cost

    traj = []
    for name in ("beam", "actuators", "no bonds"):
        m = step_cost.variant("worm", name)
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[2::7] += np.array([0.0, 1e-3, 0.0, -1e-3])  # bend it: the bonds must push back
        for _ in range(500):
            mujoco.mj_step(m, d)
        traj.append(d.qpos.copy())
    np.testing.assert_allclose(traj[0], traj[1], rtol=0, atol=1e-9)
    assert np.abs(traj[0] - traj[2]).max() > 1e-4  # the bonds did act on the bent worm


def test_presets_replays_a_runs_best_at_each_preset(tmp_path, capsys):
    from benchmarks import presets

    run = tmp_path / "run"
    res = cli("vsr_mj.main", "experiment=smoke", "morph=worm", "controller=nonsensing", "sim=coarse", f"hydra.run.dir={run}")
    assert res.returncode == 0, res.stderr
    rows = presets.main([str(run), "--sim", "coarse", "fast"])
    (row,) = rows
    assert row["evolved"] == "custom"  # smoke's n_sim = 200 is no preset's
    assert row["coarse"] != row["fast"] and all(math.isfinite(row[s]) for s in ("coarse", "fast"))
    body = table(capsys.readouterr().out)
    assert len(body) == 2 and body[0][1] == "custom" and body[1][2] == "1"


def test_step_cost_kernel_variant_is_the_kernel_robot():
    """The kernel variant's model has no tendons and its hook (`kernels.beam`) holds a bent worm together."""
    import mujoco
    import numpy as np

    from benchmarks import step_cost
    from vsr_mj.body import morphology
    from vsr_mj.body.robot import Robot
    from vsr_mj.config import PhysicsConfig

    traj = []
    for name in ("kernel", "no bonds"):
        m = step_cost.variant("worm", name)
        hook = step_cost.beam_step(Robot(morphology.builtin("worm"), PhysicsConfig(bond_layout="kernel"))) if name == "kernel" else None
        d = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, d, 0)
        d.qpos[2::7] += np.array([0.0, 1e-3, 0.0, -1e-3])
        for _ in range(500):
            if hook:
                hook(d)
            mujoco.mj_step(m, d)
        traj.append(d.qpos.copy())
    assert step_cost.variant("worm", "kernel").ntendon == 0
    assert np.abs(traj[0] - traj[1]).max() > 1e-4


def test_engine_ratio_times_each_form_without_the_engine(capsys):
    from benchmarks import engine_ratio

    argv = ["--n", "2", "--rounds", "1", "--morph", "worm", "--n-sim", "50", "--engine", "", "--forms", "beam", "stepwise", "compiled"]
    rows = engine_ratio.main(argv)
    assert [(r["morph"], r["controller"]) for r in rows] == [("worm", "nonsensing"), ("worm", "sensing")]
    assert all(r["beam"] > 0 and r["stepwise"] > 0 and r["compiled"] > 0 and r["engine"] is None for r in rows)
    body = table(capsys.readouterr().out)
    assert len(body) == 2 and body[0][:2] == ["worm", "nonsensing"] and body[0][2] == ""


def test_closed_loop_summarises_each_morph_and_controller(tmp_path, capsys):
    import csv

    from benchmarks import closed_loop

    out = tmp_path / "closed.csv"
    rows = closed_loop.main(["sim.n_sim=300", "--out", str(out)])
    assert [(r["morph"], r["controller"]) for r in rows] == [
        ("worm", "nonsensing"),
        ("worm", "sensing"),
        ("biped", "nonsensing"),
        ("biped", "sensing"),
        ("tripod", "nonsensing"),
        ("tripod", "sensing"),
    ]
    with open(closed_loop.DATA, newline="") as f:
        ref = [r for r in csv.DictReader(f) if r["morph"] == "worm" and r["controller"] == "nonsensing"]
    assert rows[0]["n"] == len(ref) == 5
    assert rows[0]["engine_mean_mm"] == pytest.approx(sum(float(r["voxelyze_mm"]) for r in ref) / 5)
    assert all(0.0 <= r["same_sign"] <= 1.0 and r["mj_mean_mm"] != r["engine_mean_mm"] for r in rows)
    with open(out, newline="") as f:
        assert csv.DictReader(f).fieldnames == closed_loop.COLUMNS
    assert len(table(capsys.readouterr().out)) == 6


def test_protocol_compares_each_cell_with_the_engine_and_answers_rq1(tmp_path, capsys):
    from benchmarks import protocol

    public = protocol.read(protocol.PUBLIC)
    base = dict(env="even", physics="voxelyze", sim="paper", n_pop="30", n_gen="200", status="complete", theta="[]")
    rows = [dict(base, morph=r["morph"], controller=r["controller"], seed=str(i), fitness_mm=repr(0.5 * float(r["voxelyze_mm"])))
            for i, r in enumerate(public)]  # fmt: skip
    rows.append(dict(base, morph="worm", controller="sensing", seed="9", fitness_mm="", sim="fast"))  # another cell, diverged
    path = write_rows_csv(tmp_path / "runs.csv", rows)
    out = tmp_path / "cells.csv"
    assert protocol.main([str(path), "--out", str(out), "--plot", str(tmp_path / "p.png")]) == 0
    printed = table(capsys.readouterr().out)
    with open(out, newline="") as f:
        got = list(csv.DictReader(f))
    worm_ns = next(c for c in got if (c["morph"], c["controller"], c["sim"]) == ("worm", "nonsensing", "paper"))
    mine = [0.5 * float(r["voxelyze_mm"]) for r in public if (r["morph"], r["controller"]) == ("worm", "nonsensing")]
    assert int(worm_ns["n"]) == 5 and float(worm_ns["mean_mm"]) == pytest.approx(sum(mine) / 5)
    assert float(worm_ns["ratio"]) == pytest.approx(sum(mine) / 5 / protocol.ENGINE["worm", "nonsensing"][0])
    assert float(worm_ns["u_p"]) < 0.05  # half the engine's distances: told apart
    fast = next(c for c in got if c["sim"] == "fast")
    assert fast["n"] == "0" and fast["engine_mean_mm"] == ""  # no engine figure outside the engine's cell
    assert (tmp_path / "p.png").stat().st_size > 0
    assert len(printed) == 7 + 3  # seven cells; RQ1 where both controllers ran: worm, biped and tripod at sim=paper
    assert [r[7] for r in printed[7:]] == ["sensing worse"] * 3 and [r[10] for r in printed[7:]] == ["sensing worse"] * 3


def test_protocol_rq1_answers_from_the_means_and_the_u_test():
    from benchmarks import protocol

    assert protocol.answer(2.0, 1.0, 0.01) == "sensing better"
    assert protocol.answer(1.0, 2.0, 0.01) == "sensing worse"
    assert protocol.answer(1.0, 2.0, 0.2) == "sensing worse (not significant)"


def test_optimisers_compares_the_two_at_their_budget_and_plots_the_runs_curves(tmp_path, capsys):
    from benchmarks import optimisers

    base = dict(env="even", physics="voxelyze", sim="fast", n_pop="4", n_gen="2", status="complete", theta="[]", morph="worm")
    rows = [dict(base, controller="sensing", ea=ea, seed=str(i), fitness_mm=repr(f), evaluations="14", simulations=sims)
            for ea, fs, sims in (("afpo", [10.0, 11.0, 12.0], "9"), ("cmaes", [20.0, 21.0, 23.0], "14"))
            for i, f in enumerate(fs)]  # fmt: skip
    path = write_rows_csv(tmp_path / "runs.csv", rows)
    sweep = tmp_path / "sweep"
    for ea in ("afpo", "cmaes"):  # two run folders of a tiny sweep, for the curves
        out = sweep / ea
        over = ["experiment=smoke", f"ea={ea}", "render.plot=false", f"hydra.run.dir={out}"]
        assert cli("vsr_mj.main", *over).returncode == 0
    out = tmp_path / "cells.csv"
    assert optimisers.main([str(path), "--out", str(out), "--curves", str(sweep), "--plot", str(tmp_path / "o.png")]) == 0
    (cell,) = list(csv.DictReader(open(out, newline="")))
    assert (cell["afpo_n"], cell["cmaes_n"], cell["afpo_evaluations"], cell["cmaes_evaluations"]) == ("3", "3", "14", "14")
    assert float(cell["ratio"]) == pytest.approx(64 / 33) and float(cell["u_p"]) == pytest.approx(0.1)
    printed = table(capsys.readouterr().out)
    assert len(printed) == 1 and "14 (9 / 14)" in printed[0]
    assert set(optimisers.curves(sweep)) == {("worm", "sensing", "afpo"), ("worm", "sensing", "cmaes")}
    assert (tmp_path / "o.png").stat().st_size > 0


def test_optimisers_compares_two_controllers_the_same_way():
    from benchmarks import optimisers

    base = dict(env="even", physics="voxelyze", sim="fast", n_pop="4", n_gen="2", morph="tripod", evaluations="14", simulations="9")
    rows = [dict(base, controller=c, seed=str(i), fitness_mm=repr(f)) for c, fs in (("sensing", [1.0, 2.0]), ("distributed", [4.0, 6.0]))
            for i, f in enumerate(fs)]  # fmt: skip
    (cell,) = optimisers.compare(rows, "controller", "sensing", "distributed")
    assert cell["ea"] == "afpo" and (cell["sensing_n"], cell["distributed_n"]) == (2, 2)  # no ea column: AFPO's runs
    assert cell["ratio"] == pytest.approx(5.0 / 1.5)


def test_codesign_measures_a_mixed_generation_against_one_body(capsys):
    from benchmarks import codesign

    rows = codesign.main(["--pop", "4", "--grid", "3x1x2", "--n-sim", "50", "--generations", "2", "--repeat", "1"])
    assert [r["generation"] for r in rows[:5]] == [
        "mixed, robots built",
        "mixed, robots cached",
        "mixed, robots cached, one Batch per body",
        "AFPO generations 1..2 (mean)",
        "AFPO generations 1..2 (mean), one Batch per body",
    ]
    assert rows[-2]["generation"].startswith("single body of the mean size") and rows[-1]["generation"].startswith(
        "single body, the most common"
    )
    assert rows[-2]["bodies"] == rows[-1]["bodies"] == 1 and rows[0]["bodies"] >= 1 and all(r["us_voxel_step"] > 0 for r in rows)
    assert rows[0]["individuals"] == rows[1]["individuals"] <= 4  # the viable ones: only they are simulated
    assert 1 <= rows[0]["sizes"] <= rows[0]["bodies"]  # a Batch per voxel count, at most one per body
    assert rows[3]["bodies"] == rows[4]["bodies"] and rows[3]["individuals"] == rows[4]["individuals"]  # the same generations
    assert len(table(capsys.readouterr().out)) == 7


def test_bodies_compares_evolved_bodies_with_the_best_fixed_one_at_one_budget(tmp_path, capsys):
    from benchmarks import bodies

    cols = ["run", "morph", "controller", "env", "sim", "ea", "n_pop", "n_gen", "seed", "status", "fitness_mm", "evaluations", "voxels"]
    data = [
        ("worm", "nonsensing", [100.0, 110.0], ""),
        ("biped", "nonsensing", [150.0, 170.0], ""),
        ("direct", "nonsensing", [200.0, 220.0, 240.0], "9"),
        ("direct", "distributed", [50.0, 70.0], "5"),
        ("worm", "distributed", [90.0, 80.0], ""),
    ]
    lines = [",".join(cols)]
    for morph, ctrl, values, vox in data:
        for seed, v in enumerate(values):
            lines.append(f"{morph}/{ctrl}/seed{seed},{morph},{ctrl},even,fast,afpo,30,100,{seed},complete,{v},3130,{vox}")
    lines.append("other/seed0,direct,nonsensing,even,paper,afpo,30,100,0,complete,999,3130,4")  # another setup: left out
    path = tmp_path / "runs.csv"
    path.write_text("\n".join(lines) + "\n")
    cells = {(c["body"], c["controller"]): c for c in bodies.main([str(path), str(path)])}  # a table given twice counts once
    d = cells["direct", "nonsensing"]
    assert (d["runs"], d["mean_mm"], d["against"], d["voxels_mean"]) == (3, 220.0, "biped", 9.0)
    assert d["p"] == pytest.approx(bodies.u_test([200.0, 220.0, 240.0], [150.0, 170.0]))
    assert cells["direct", "distributed"]["against"] == "worm" and cells["biped", "nonsensing"]["voxels_min"] == 6
    assert [c["body"] for c in cells.values()][:3] == ["worm", "biped", "direct"]  # fixed bodies first
    assert len(table(capsys.readouterr().out)) == 5


def test_padding_keeps_a_robots_addresses_and_compares_every_viable_body(capsys):
    import numpy as np

    from benchmarks import padding
    from vsr_mj.body import morphology
    from vsr_mj.body.robot import Robot

    robot = Robot(morphology.builtin("worm"))
    big = padding.padded(robot, 7)
    assert big.model.nbody == robot.model.nbody + 3 and big.model.nq == robot.model.nq + 21
    assert np.array_equal(big.model.key_qpos[big.rest_key][: robot.model.nq], robot.model.key_qpos[robot.rest_key])
    out = padding.main(["--bodies", "6", "--pad", "8", "--n-sim", "30"])
    # 30 steps: no voxel reaches another, so no contact and no solver: every body bit for bit
    assert out["same"] >= 1 and out["different"] == [] and "bit for bit:" in capsys.readouterr().out


def test_flags_tells_a_stage_the_model_lacks_from_one_it_needs(capsys):
    from benchmarks import flags

    rows = flags.main(["--morph", "worm", "--n", "2", "--rounds", "1", "--n-sim", "200", "--flags", "SPRING,DAMPER", "GRAVITY"])
    same = {r["flags"]: r["same"] for r in rows}
    assert same == {"as built": True, "SPRING,DAMPER": True, "GRAVITY": False}  # no joint springs; gravity is physics
    assert all(r["ms"] > 0 for r in rows)
    with pytest.raises(SystemExit, match="unknown flag 'GRAVITEE'"):
        flags.main(["--flags", "GRAVITEE"])
