"""The CLI explains itself: --help, --cfg of a config a run refuses, the Quick start's own controller, smoke's limits."""

import logging
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, SMALL, cli, group_options

from vsr_mj.physics import terrain
from vsr_mj.runs.cli import EXIT_CONFIG, EXIT_DIVERGED, EXIT_FAILED, EXIT_INTERRUPTED
from vsr_mj.system import records

README = (ROOT / "README.md").read_text(encoding="utf-8")
QUICK_START = README.split("\n## Quick start\n")[1].split("\n## ")[0]
WAVE = "examples.my_controller.Wave"


def main(*args):
    return cli("vsr_mj.main", *args)


def from_the_root(*args):
    """`python -m args` from the repository root as a user runs it: no PYTHONPATH of the test run's."""
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    return subprocess.run([sys.executable, "-m", *args], cwd=ROOT, capture_output=True, text=True, timeout=300, env=env)


# ---------------------------------------------------------------------------- --help
def test_help_says_what_it_does_the_commands_the_exit_statuses_and_the_groups():
    res = main("--help")
    assert res.returncode == 0, res.stderr
    lines = res.stdout.splitlines()
    first = "\n".join(lines[:25])  # the first screen
    assert "one evolutionary run" in first and "with -m, a sweep" in first and "writes its records" in first
    for command in ("experiment=smoke", "resume=true", "-m ", "hydra/launcher=processes", "--cfg job", "vsr_mj.render", "vsr_mj.report"):
        assert command in first, command
    for code, what in [
        (0, "done"),
        (EXIT_FAILED, "a sweep with a failed job"),
        (EXIT_CONFIG, "a config or input mistake"),
        (EXIT_DIVERGED, "every evaluation diverged"),
        (EXIT_INTERRUPTED, "Ctrl-C"),
    ]:
        assert f"{code} {what}" in first, code
    assert "README.md" in first and "docs/" in first
    start = lines.index("== Config groups: group=option ==") + 1
    shown = dict(line.split(": ", 1) for line in lines[start : lines.index("", start)])
    groups = sorted(p.name for p in (ROOT / "conf").iterdir() if p.is_dir() and p.name != "hydra" and any(p.glob("*.yaml")))
    assert sorted(shown) == groups and all(shown[g] == ", ".join(group_options(g)) for g in groups)
    assert "powered by hydra" not in res.stdout.lower()
    assert "youngs_modulus_pa" not in res.stdout  # the config is --cfg job's to print, not --help's


def test_hydra_help_stays_hydras():
    res = main("--hydra-help")
    assert res.returncode == 0 and "== Flags ==" in res.stdout and "hydra/launcher: " in res.stdout


# ---------------------------------------------------------------------------- --cfg
def test_cfg_of_a_config_a_run_refuses_is_the_runs_one_line_and_exit_2(tmp_path):
    run = main(*SMALL, "seed=-1", f"hydra.run.dir={tmp_path / 'run'}")
    for flag in ("--cfg", "-c"):
        shown = main(flag, "job", "seed=-1")
        assert shown.returncode == run.returncode == 2
        assert shown.stderr == run.stderr == "vsr_mj.main: error: seed: must be >= 0, got -1\n"
        assert shown.stdout == ""  # no config printed


def test_cfg_of_a_good_config_prints_it_and_exits_0():
    res = main("--cfg", "job", "seed=3", "morph=biped")
    assert res.returncode == 0, res.stderr
    assert "seed: 3" in res.stdout and "name: biped" in res.stdout


def test_cfg_reads_a_config_dir_as_a_run_does(tmp_path):
    (tmp_path / "morph").mkdir()
    (tmp_path / "morph" / "ell.yaml").write_text('name: ell\nlayers:\n  - ["#..", "###"]\n')
    (tmp_path / "morph" / "bad.yaml").write_text('name: ../bad\nlayers:\n  - ["##"]\n')
    ok = main("--config-dir", str(tmp_path), "--cfg", "job", "morph=ell")
    assert ok.returncode == 0 and "name: ell" in ok.stdout, ok.stderr
    bad = main(f"--config-dir={tmp_path}", "--cfg", "job", "morph=bad")
    assert bad.returncode == 2 and bad.stderr.startswith("vsr_mj.main: error: morph.name: '../bad' is not a valid name"), bad.stderr
    unknown = main("--cfg", "job", "morph=bad")  # not without the folder: Hydra's composition error, as a run's
    assert unknown.returncode == 1 and "morph" in unknown.stderr


# ---------------------------------------------------------------------------- the Quick start's own controller
def test_the_quick_start_names_the_controller_that_ships():
    assert f"printf 'name: mine\\ncls: {WAVE}\\n' > myconf/controller/mine.yaml" in QUICK_START
    assert f"--allow-controller {WAVE}" in QUICK_START
    assert (ROOT / "examples" / "my_controller.py").is_file()


@pytest.fixture(scope="module")
def mine_run(tmp_path_factory):
    """The Quick start's own-controller run, as pasted from the repository root (a process of its own)."""
    d = tmp_path_factory.mktemp("mine")
    (d / "myconf" / "controller").mkdir(parents=True)
    (d / "myconf" / "controller" / "mine.yaml").write_text(f"name: mine\ncls: {WAVE}\n")
    res = from_the_root(
        "vsr_mj.main", "--config-dir", str(d / "myconf"), "controller=mine", "experiment=smoke", f"hydra.run.dir={d / 'run'}"
    )
    assert res.returncode == 0, res.stderr
    return d / "run"


@pytest.mark.slow
def test_the_example_controller_evolves_through_the_cli(mine_run):
    best = records.read_json(mine_run / records.BEST)
    assert best["cls"] == WAVE and best["controller"] == "mine" and best["n_params"] == len(best["theta"]) == 2
    assert records.read_json(mine_run / records.RESULT)["status"] == "complete"


@pytest.mark.slow
def test_its_run_renders_when_allowed_and_a_one_frame_video_says_why(mine_run, tmp_path, needs_gl):
    run = tmp_path / "run"
    shutil.copytree(mine_run, run)
    res = from_the_root("vsr_mj.render", str(run), "--allow-controller", WAVE, "--width", "64", "--height", "48")
    assert res.returncode == 0, res.stderr
    assert (run / "video.mp4").stat().st_size > 0
    assert "video.mp4 is a single frame: 28 ms of simulated time (sim.n_sim = 200 steps of 0.14 ms) at 30 frames/s" in res.stderr


def test_the_example_controller_is_a_wave_within_its_bounds():
    from examples.my_controller import Wave

    ctrl = Wave(4, s0_m=0.01, delta_s_m=0.001, frequency_hz=40.0, control_period_s=1.4e-4)
    theta = ctrl.random(np.random.default_rng(0), 5)
    lo, hi = ctrl.bounds()
    assert theta.shape == (5, ctrl.n_params) == (5, 2) and np.all((lo <= theta) & (theta <= hi))
    policy, out = ctrl.bind(theta), np.empty((5, 4))
    for k in range(0, 200, 7):
        sides = policy.act(k, None, out)
        assert sides is out and np.all(np.abs(sides - 0.01) <= theta[:, :1] * 0.001 + 1e-15)
    assert not np.allclose(out[:, 0], out[:, 1])  # a wave: consecutive voxels out of phase


# ---------------------------------------------------------------------------- where a user meets smoke's limits
def test_a_smoke_run_on_hills_says_it_cannot_reach_them(tmp_path):
    res = main(*SMALL, "env=hilly", "controller=nonsensing", f"hydra.run.dir={tmp_path}")
    assert res.returncode == 0, res.stderr
    lines = [line for line in res.stdout.splitlines() if "out of reach" in line]
    assert len(lines) == 1, res.stdout
    assert "env.terrain (hilly) starts 20 mm ahead of the robot" in lines[0] and "28 ms of simulated time (sim.n_sim = 200" in lines[0]
    assert "out of reach" in (tmp_path / "main.log").read_text()


def hills(start):
    return terrain.build({"type": "hilly", "height": 1.0, "wavelength": 8, "start": start}, 0.01, 4)


@pytest.mark.parametrize(
    "grounds, n_sim, warned",
    [
        ({"env.terrain": 2}, 200, "env.terrain"),  # experiment=smoke: 28 ms for 20 mm
        ({"env.terrain": 2}, 10_000, None),  # the paper's 1.4 s
        ({"env.terrain": None, "env.terrains.far": 5, "env.terrains.near": 3}, 200, "env.terrains.near"),  # validation only: the nearest
        ({"env.terrain": 2, "env.terrains.under": -1}, 200, None),  # the robot starts on one
        ({"env.terrain": 0.1}, 200, None),  # 1 mm: within reach
        ({"env.terrain": None}, 200, None),  # flat
    ],
)
def test_a_terrain_out_of_reach_is_the_simulated_time_against_the_nearest(grounds, n_sim, warned, caplog):
    grounds = {k: None if v is None else hills(v) for k, v in grounds.items()}
    with caplog.at_level(logging.WARNING, logger="vsr_mj.physics.terrain"):
        assert terrain.warn_if_out_of_reach(grounds, 0.01, n_sim, 1.4e-4) is (warned is not None)
    messages = [r.getMessage() for r in caplog.records if r.name == "vsr_mj.physics.terrain"]
    assert len(messages) == (warned is not None) and all(m.startswith(f"{warned} (hilly) starts") for m in messages)


def test_resume_on_a_folder_with_nothing_to_resume_says_so_and_starts_a_new_run(tmp_path):
    out = tmp_path / "fresh"
    res = cli("vsr_mj.main", "experiment=smoke", "render.plot=false", "resume=true", f"hydra.run.dir={out}")
    said = res.stdout + res.stderr
    assert res.returncode == 0 and "holds no checkpoint to resume: starting a new run there" in said
    assert (out / "result.json").exists() and "holds no checkpoint" in (out / "main.log").read_text()
