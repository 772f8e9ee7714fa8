"""The learned planners' model-file cache: one read per file content on disk."""

from __future__ import annotations

import os
import re

import pytest

from safpick.planner.learned.file_cache import cached_by_file


def test_a_file_is_read_once_until_it_is_rewritten_and_any_spelling_of_its_path_shares_it(
    tmp_path, monkeypatch
):
    reads = []

    @cached_by_file
    def load(path: str) -> str:
        reads.append(path)
        with open(path) as f:
            return f.read()

    model = tmp_path / "model.pt"
    model.write_text("first")
    monkeypatch.chdir(tmp_path)
    assert load(str(model)) == "first" and load("./model.pt") == "first"
    assert reads == [str(model.resolve())]  # read once, by its resolved path
    model.write_text("second")
    stat = model.stat()
    os.utime(model, ns=(stat.st_atime_ns, stat.st_mtime_ns + 1_000_000))  # rewritten: a new mtime
    assert load(str(model)) == "second" and len(reads) == 2


def test_a_missing_file_is_left_to_the_loader_to_refuse_and_read_once_it_exists(tmp_path, monkeypatch):
    @cached_by_file
    def load(path: str) -> str:
        try:
            with open(path) as f:
                return f.read()
        except FileNotFoundError:
            raise ValueError(f"{path}: checkpoint not found") from None

    monkeypatch.chdir(tmp_path)
    expected = f"{tmp_path.resolve() / 'nope.pt'}: checkpoint not found"
    with pytest.raises(ValueError, match=f"^{re.escape(expected)}$"):
        load("nope.pt")  # the loader is given the resolved path
    (tmp_path / "nope.pt").write_text("made since")
    assert load("nope.pt") == "made since"  # a refusal is not cached
