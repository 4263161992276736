"""Replaying a run's best from its record: the recorded trajectory, bit for bit."""

import shutil

import numpy as np
import pytest

from vsr_mj.system import records
from vsr_mj.views import replay


@pytest.fixture
def run_dir(uneven_run):
    return uneven_run


def test_replay_is_the_recorded_trajectory_bit_for_bit(run_dir):
    traj = records.read_npz(run_dir / records.TRAJECTORIES)
    for scenario in ("uneven", "step"):
        rep = replay.replay(run_dir, scenario)
        np.testing.assert_array_equal(rep.com, traj[f"com_{scenario}"])
        assert rep.scenario == scenario and rep.sides.shape == (400, 6) and rep.qpos.shape[0] == 401


def test_last_finite_is_the_step_before_the_first_non_finite_state():
    def rep(bad_rows):
        qpos = np.zeros((5, 2))
        qpos[bad_rows, 1] = np.nan
        return replay.Replay("run", "flat", None, 0.0, np.zeros((5, 3)), qpos, np.zeros((4, 6)), np.zeros((4, 3)), 1e-3)

    assert replay.last_finite(rep([])) == 4  # len(sides): the whole replay
    assert replay.last_finite(rep([3, 4])) == 2
    assert replay.last_finite(rep([0])) == 0  # never negative


def test_a_best_record_whose_config_is_huge_is_refused_before_it_becomes_a_config(finished_run, tmp_path):
    """Bounded size, bounded time: a 100,000-value config in best.json is refused by counting, not merged."""
    run = tmp_path / "run"
    shutil.copytree(finished_run, run)
    best = records.read_json(run / records.BEST)
    best["config"]["controller"]["params"] = {"big": list(range(100_000))}
    records.write_json(run / records.BEST, best)
    with pytest.raises(records.RecordError, match=rf"best.json: field config: more than {records.MAX_CONFIG_VALUES} values"):
        replay.best_config(run)
    best["config"]["controller"]["params"] = {}
    records.write_json(run / records.BEST, best)
    assert replay.best_config(run)[1].controller.name == "nonsensing"  # the same record, of a real size, reads
