"""`vsr_mj.runs.slurm.wait` on its own, without a cluster: how it tells that a Slurm job has ended."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import pytest

slurm = pytest.importorskip("vsr_mj.runs.slurm", reason="submitit is not installed (pip install -e '.[sweep]')")


def _job(tmp_path: Path, job_id: str, sacct: str):
    return SimpleNamespace(job_id=job_id, state=sacct, paths=SimpleNamespace(result_pickle=tmp_path / f"{job_id}_result.pkl"))


def test_a_requeued_job_that_sacct_calls_failed_is_waited_for_while_squeue_lists_it(tmp_path, monkeypatch):
    """After a time-limit requeue, sacct can still report how the last run ended (FAILED) while
    squeue lists the job PENDING: the sweep waits for it, and takes its result when it comes."""
    job = _job(tmp_path, "7_0", "FAILED")
    polls = iter([{"7_0": "PENDING"}, {"7_0": "RUNNING"}])

    def squeue(ids):
        states = next(polls, {})
        if not states:  # the requeued run has finished and written its result
            job.paths.result_pickle.write_bytes(b"")
        return states

    monkeypatch.setattr(slurm, "squeue_states", squeue)
    assert slurm.wait([job], poll_s=0) == {"7_0": "RESULT"}


def test_a_job_that_squeue_no_longer_lists_has_ended_in_sacct_s_state_or_squeue_s(tmp_path, monkeypatch):
    failed, cancelled, gone = _job(tmp_path, "8_0", "FAILED"), _job(tmp_path, "8_1", "UNKNOWN"), _job(tmp_path, "8_2", "RUNNING")
    monkeypatch.setattr(slurm, "squeue_states", lambda ids: {"8_1": "CANCELLED"})
    assert slurm.wait([failed, cancelled, gone], poll_s=0) == {"8_0": "FAILED", "8_1": "CANCELLED", "8_2": "ENDED"}
