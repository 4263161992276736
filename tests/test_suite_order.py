"""The suite's own scheduling (tests/conftest.py): how many workers `-n auto` starts, and the order xdist splits."""

from __future__ import annotations

from types import SimpleNamespace

import conftest
import pytest

from vsr_mj.system.cores import usable_cores


class _Item:
    def __init__(self, name: str, marker: str | None):
        self.name, self.marker = name, marker

    def get_closest_marker(self, name):
        return name if name == self.marker else None


def _chunks(n: int, slurm_up: bool, monkeypatch) -> list[list[_Item]]:
    """The collection ordered for `n` workers, cut as xdist's split cuts it."""
    monkeypatch.setattr(conftest, "slurm_problem", lambda: None if slurm_up else "no Slurm here")
    items = (
        [_Item(f"q{i}", None) for i in range(30)] + [_Item(f"S{i}", "slow") for i in range(6)] + [_Item(f"s{i}", "slurm") for i in range(2)]
    )
    conftest.pytest_collection_modifyitems(SimpleNamespace(workerinput={"workercount": n}), items)
    assert sorted(i.name for i in items) == sorted([f"q{i}" for i in range(30)] + [f"S{i}" for i in range(6)] + ["s0", "s1"])
    out, left = [], len(items)
    for k in range(n):
        size = left // (n - k)
        out.append(items[len(items) - left : len(items) - left + size])
        left -= size
    return out


@pytest.mark.parametrize("slurm_up", [True, False])
def test_auto_starts_a_worker_per_core_and_one_more_where_slurm_answers(slurm_up, monkeypatch):
    monkeypatch.setattr(conftest, "slurm_problem", lambda: None if slurm_up else "no Slurm here")
    assert conftest.pytest_xdist_auto_num_workers(SimpleNamespace()) == usable_cores() + slurm_up


def test_with_slurm_its_worker_gets_no_slow_test_and_the_others_start_on_theirs(monkeypatch):
    first, *others = _chunks(3, True, monkeypatch)
    assert [i.marker for i in first[:2]] == ["slurm", "slurm"] and not any(i.marker == "slow" for i in first)
    for chunk in others:
        assert [i.marker for i in chunk[:3]] == ["slow"] * 3 and not any(i.marker for i in chunk[3:])


def test_without_slurm_every_worker_starts_on_its_share_of_the_long_tests(monkeypatch):
    for chunk in _chunks(2, False, monkeypatch):
        long = [i.marker for i in chunk[:4]]
        assert long.count("slurm") == 1 and long.count("slow") == 3 and not any(i.marker for i in chunk[4:])


def test_without_workers_the_long_tests_come_first(monkeypatch):
    (only,) = _chunks(1, True, monkeypatch)
    assert [i.marker for i in only[:8]] == ["slurm"] * 2 + ["slow"] * 6
