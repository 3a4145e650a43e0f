"""unknown_name: a registry's few names are listed in full, a dataset's thousands of ids are cut."""
from __future__ import annotations

from benchmark.errors import unknown_name

IDS = [f"scene_{i:04d}_seq_000" for i in range(50)]


def test_short_list_in_full() -> None:
    err = unknown_name("view", "haed", ["pelvis", "head"], limit=5)
    assert str(err) == "unknown view 'haed'. Did you mean 'head'? Valid: head, pelvis"


def test_long_list_cut_with_count_and_close_matches() -> None:
    msg = str(unknown_name("sequence", "scene_0007_seq_001", IDS, limit=3))
    assert msg.startswith("unknown sequence 'scene_0007_seq_001'. Did you mean one of 'scene_0007_seq_000', ")
    assert msg.endswith("Valid (50): scene_0000_seq_000, scene_0001_seq_000, scene_0002_seq_000 and 47 more")


def test_long_list_without_close_match() -> None:
    assert str(unknown_name("sequence", "xyz", IDS, limit=2)) == (
        "unknown sequence 'xyz'. Valid (50): scene_0000_seq_000, scene_0001_seq_000 and 48 more")
