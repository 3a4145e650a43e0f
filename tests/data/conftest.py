from __future__ import annotations

import pytest

from benchmark.data.format import Dataset, open_dataset
from benchmark.data.generate import generate_dataset
from benchmark.data.splits import Split, read_split, write_split

from .fake_sim import FakeConfig, fake_simulate


@pytest.fixture(scope="session")
def fake_dataset(tmp_path_factory: pytest.TempPathFactory) -> Dataset:
    out = tmp_path_factory.mktemp("ds") / "fake_tiny"
    generate_dataset(FakeConfig(), out, progress=False, simulate=fake_simulate)
    return open_dataset(out)


@pytest.fixture(scope="session")
def fake_split(fake_dataset: Dataset, tmp_path_factory: pytest.TempPathFactory) -> Split:
    return read_split(write_split(fake_dataset, folder=tmp_path_factory.mktemp("splits")))
