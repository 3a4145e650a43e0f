"""The rows of Tables 1 and 2 (benchmark/results/table_specs.py) are exactly the runs of the experiments
that fill them (benchmark/conf/experiment/paper_table*.yaml), on the tables' splits."""
from __future__ import annotations

import pytest
from hydra import compose, initialize_config_module

from benchmark.results.schema import SPLITS
from benchmark.results.table_specs import PRIOR_MODEL, TABLES, RowKey
from benchmark.train.experiments import entry_overrides

#: Each table and the experiment that runs its rows (the supplement's tables reuse these rows).
EXPERIMENT_OF = {"table1": "paper_table1", "table2": "paper_table2"}


def _experiment_rows(name: str) -> tuple[list[RowKey], list[str]]:
    """The row key each run of experiment ``name`` produces (its model config composed), and its splits."""
    with initialize_config_module(config_module="benchmark.conf", version_base="1.3"):
        experiment = compose(config_name="config", overrides=[f"experiment={name}"]).experiment
        keys = []
        for entry in experiment.runs:
            model = compose(config_name="config", overrides=entry_overrides(entry)).model
            keys.append(RowKey(model=model.name, views=model.views if isinstance(model.views, str)
                               else "+".join(model.views), modality=model.modality, map=model.map))
    return keys, list(experiment.splits)


@pytest.mark.parametrize("table", EXPERIMENT_OF)
def test_table_rows_are_the_experiments_runs(table: str) -> None:
    spec = next(s for s in TABLES if s.name == table)
    keys, splits = _experiment_rows(EXPERIMENT_OF[table])
    assert sorted(splits) == sorted(SPLITS)
    runs = [k for k in keys if k.model != PRIOR_MODEL]
    assert len(runs) == len(set(runs)), f"{EXPERIMENT_OF[table]} lists a run twice"
    assert {k.text for k in runs} == {row.key.text for row in spec.rows}
    assert len(keys) - len(runs) == 1  # the floor row, which the tables add for every prior result


def test_every_table_row_is_run_by_an_experiment() -> None:
    """The supplement's and the gated tables' rows are Table 1's and 2's, so the experiments fill them too."""
    run = {k.text for name in EXPERIMENT_OF.values() for k in _experiment_rows(name)[0]}
    assert {row.key.text for spec in TABLES for row in spec.rows} <= run
