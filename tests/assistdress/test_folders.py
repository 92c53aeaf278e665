"""New output folders: runs started in the same second each get a folder of their own."""

from __future__ import annotations

import multiprocessing

import pytest

from assistdress import folders
from assistdress.folders import new_folder


@pytest.fixture
def same_second(monkeypatch):
    monkeypatch.setattr(folders.time, "strftime", lambda fmt: "20261224-101500")


def test_a_taken_name_gets_the_next_number(tmp_path, same_second):
    made = [new_folder(tmp_path / "runs", "robe") for _ in range(3)]
    assert [p.name for p in made] == [
        "robe-20261224-101500",
        "robe-20261224-101500-2",
        "robe-20261224-101500-3",
    ]
    assert all(p.is_dir() for p in made)


def test_processes_starting_together_never_share_a_folder(tmp_path, same_second):
    ctx = multiprocessing.get_context("fork")  # the children keep the patched clock
    with ctx.Pool(4) as pool:
        made = pool.starmap(new_folder, [(tmp_path, "robe")] * 8)
    assert len(set(made)) == 8
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in made)
