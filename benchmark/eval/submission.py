"""`copilot-bench submit BUNDLE`: predictions handed in without code, scored into results the board takes.

A team that cannot share its code is ranked from a bundle folder (docs/metrics.md, "Submissions")::

    BUNDLE/
        submission.json                                  who and what (SUBMISSION_KEYS)
        unseen_motions.parquet [unseen_motions.maps.npy] predictions for a split's fixed test subset
        unseen_scenes.parquet  [unseen_scenes.maps.npy]

Each predictions file is validated against the split's test labels of the named dataset exactly as
``score`` does (every window once, probabilities in [0, 1], maps that sum to 1) and scored with the
command's bootstrap into a ``result.json`` under ``<runs>/<data>/<protocol>/<row>-submission/<split>/``,
with the predictions beside it, so ``tables`` publishes it in the "Other models" table with the paired
difference from the paper's model.
"""
from __future__ import annotations

import json
import shutil
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from benchmark.atomic import sha256_file
from benchmark.constants import MODALITIES, SPLIT_TEST_SUBSET
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.names import check_name

SUBMISSION_FILE = "submission.json"
#: The metadata a bundle gives: required keys, and optional ones with their defaults.
SUBMISSION_KEYS: dict[str, Any] = {"name": None, "dataset": None, "protocol": None, "views": None, "modality": None,
                                   "map": None, "num_parameters": None, "package": "", "version": "",
                                   "description": ""}
_OPTIONAL = ("package", "version", "description")


def read_submission(bundle: Path) -> dict[str, Any]:
    """The bundle's metadata, every key checked; errors name the file, the key and the valid values."""
    from benchmark.views import resolve_views

    path = bundle / SUBMISSION_FILE
    if not bundle.is_dir():
        raise BenchmarkError(f"submission bundle {bundle} is not a folder (it holds {SUBMISSION_FILE} and "
                             f"<split>.parquet files, docs/metrics.md)")
    try:
        meta = json.loads(path.read_text())
    except FileNotFoundError:
        raise BenchmarkError(f"submission bundle {bundle} has no {SUBMISSION_FILE}") from None
    except (OSError, ValueError) as exc:
        raise BenchmarkError(f"{path}: not valid JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise BenchmarkError(f"{path}: must be a JSON object")
    unknown = sorted(set(meta) - set(SUBMISSION_KEYS))
    missing = sorted(k for k in SUBMISSION_KEYS if k not in meta and k not in _OPTIONAL)
    if unknown or missing:
        raise BenchmarkError(f"{path}: {'unknown key(s) ' + ', '.join(unknown) if unknown else ''}"
                             f"{'; ' if unknown and missing else ''}"
                             f"{'missing key(s) ' + ', '.join(missing) if missing else ''}; "
                             f"valid: {', '.join(SUBMISSION_KEYS)}")
    meta = {**{k: SUBMISSION_KEYS[k] for k in _OPTIONAL}, **meta}
    for key in ("name", "dataset", "protocol"):
        check_name(f"{path.name} {key}", meta[key])
    if meta["modality"] not in MODALITIES:
        raise unknown_name(f"{path.name} modality", meta["modality"], MODALITIES)
    if not isinstance(meta["map"], bool):
        raise BenchmarkError(f"{path}: map must be true or false, got {meta['map']!r}")
    n = meta["num_parameters"]
    if not isinstance(n, int) or isinstance(n, bool) or n < 0:
        raise BenchmarkError(f"{path}: num_parameters must be an integer >= 0, got {n!r}")
    resolve_views(meta["views"] if isinstance(meta["views"], str) else list(meta["views"]))
    return meta


def submit_command(cfg: DictConfig) -> None:
    from benchmark.eval.evaluate import bootstrap_unit, data_provenance, split_provenance
    from benchmark.eval.rescore import kl_from_maps, load_predictions
    from benchmark.results.provenance import provenance
    from benchmark.results.runs import model_key, views_key
    from benchmark.results.schema import RESULT_FILE, SCHEMA_VERSION, validate_result, write_result
    from benchmark.results.scoring import PREDICTIONS_FILE, maps_file, score
    from benchmark.results.summary import summary_lines

    if not cfg.bundle:
        raise BenchmarkError("submit needs a bundle folder: submit BUNDLE (docs/metrics.md, \"Submissions\")")
    bundle = Path(str(cfg.bundle))
    meta = read_submission(bundle)
    splits = [s for s in SPLIT_TEST_SUBSET if (bundle / f"{s}.parquet").is_file()]
    if not splits:
        raise BenchmarkError(f"submission bundle {bundle} holds no predictions: expected "
                             f"{' and/or '.join(f'{s}.parquet' for s in SPLIT_TEST_SUBSET)}")
    model = {"name": meta["name"], "views": meta["views"], "modality": meta["modality"], "map": meta["map"]}
    folder = Path(cfg.paths.runs) / meta["dataset"] / meta["protocol"] / model_key(model, size="submission")
    for split in splits:
        eval_dir = folder / split
        if (eval_dir / RESULT_FILE).exists():
            raise BenchmarkError(f"{eval_dir / RESULT_FILE} exists: this bundle's {split} was scored already; "
                                 "delete that folder to score it again")
        c = cfg.copy()
        OmegaConf.update(c, "data.name", meta["dataset"])
        OmegaConf.update(c, "split.name", split)
        OmegaConf.update(c, "subset", None)
        source = bundle / f"{split}.parquet"
        path, predictions, maps, labels, data = load_predictions(c, source)
        kl = None if maps is None else kl_from_maps(data, maps, predictions.index.to_numpy())
        scores = score(labels, predictions, kl=kl, n_boot=int(cfg.bootstrap.replicates), seed=int(cfg.bootstrap.seed),
                       unit=bootstrap_unit(cfg, subset=data.subset, split=data.split))
        eval_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(source, eval_dir / PREDICTIONS_FILE)
        if maps is not None:
            shutil.copyfile(maps_file(source), maps_file(eval_dir / PREDICTIONS_FILE))
        dataset = data.dataset

        record = validate_result({
            "schema_version": SCHEMA_VERSION, "run_id": str(eval_dir.relative_to(Path(cfg.paths.runs))),
            "status": "complete", "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            "model": {"name": meta["name"], "views": meta["views"], "modality": meta["modality"], "map": meta["map"],
                      "size": "submission", "num_parameters": meta["num_parameters"]},
            "protocol": meta["protocol"], "data": data_provenance(dataset),
            "split": split_provenance(split, SPLIT_TEST_SUBSET[split], data.split),
            "counts": scores.counts,
            "metrics": {k: (None if v is None else v.to_dict()) for k, v in scores.metrics.items()},
            "curves": scores.curves, "seeds": {"seed": 0, "bootstrap_seed": int(cfg.bootstrap.seed)},
            "provenance": provenance(), "timing": {"train_wall_s": None, "eval_wall_s": None, "total_wall_s": None},
            "artifacts": {"predictions": {"file": PREDICTIONS_FILE,
                                          "sha256": sha256_file(eval_dir / PREDICTIONS_FILE)}},
            "settings": {"submission": {**meta, "views": views_key(meta["views"])},
                         "bootstrap": OmegaConf.to_container(cfg.bootstrap, resolve=True),
                         "adapter_code": {"adapter": meta["name"], "module": None,
                                          "distribution": meta["package"] or None, "version": meta["version"] or None,
                                          "source_sha256": None}},
        }, source=str(eval_dir / RESULT_FILE))
        write_result(record, eval_dir / RESULT_FILE)
        print(f"scored {source} on {meta['dataset']}/{split} ({scores.counts['windows']} windows):")
        print("\n".join(f"  {line}" for line in summary_lines(record.metrics)))
    print(folder)
