"""`copilot-bench <command> [key=value ...]`: one entry point, Hydra underneath.

The first argument picks the command; everything after it is a Hydra override list, so
`-m` sweeps, `--cfg job` and config groups work for every command. Errors a user can
cause are printed as one line and exit with status 2.
"""
from __future__ import annotations

import errno
import os
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from benchmark.conf import option_names
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.memory import retain_freed_memory
from benchmark.validation import GROUPS, check_overrides, check_settings

#: Launchers (benchmark/conf/hydra/launcher/) whose plugin is an optional extra: name -> (module, extra).
OPTIONAL_LAUNCHERS = {"slurm": ("hydra_plugins.hydra_submitit_launcher", "slurm")}
#: Commands whose first positional argument becomes an override.
POSITIONAL = {"score": "predictions", "import-official": "source", "ls": "what", "compare": "predictions",
              "curves": "checkpoint", "evaluate": "checkpoint", "submit": "bundle"}
#: Commands that read the dataset a predictions file was made on from the record beside it.
FOLLOW_PREDICTIONS = ("score", "validate", "compare")
USAGE = """usage: copilot-bench <command> [key=value ...]

commands:
  run              train (or reuse) and evaluate:  run model=<adapter> split=unseen_motions|unseen_scenes
  generate         build a synthetic dataset:      generate data=synth_small [workers=2] [shard=k/n] [merge=true]
  verify           re-hash a dataset's files:      verify data=<tier>
  make-split       write a dataset's split file:   make-split data=<tier> [split_version=1|2]
  show             sample pictures:                show data=<tier> sample=<sample_id> [out=DIR]
  export-official  write the authors' layout:      export-official data=<tier> out=DIR
  import-official  read the authors' layout:       import-official DIR name=NAME
  ls               list adapters | datasets | splits | protocols | experiments
  validate         check a config, or a predictions file (predictions=FILE), without running
  evaluate         score a trained model on any dataset: evaluate MODEL data=NAME [subset=test_unseen_scenes|all|...]
  submit           score a bundle of predictions:  submit BUNDLE (submission.json + <split>.parquet; no code)
  score            re-score saved predictions:     score PREDICTIONS split=... [data=...]
  compare          paired bootstrap of two runs:   compare PREDICTIONS_A other=PREDICTIONS_B split=...
  tables           rebuild leaderboards from result files
  profile          parameters, FLOPs, latency:     profile model=<adapter> [size=cpu|paper]
  avoid            closed-loop collision avoidance in the simulator
  predict          run a checkpoint on real videos
  figures          paper-style heatmap / attention figures for a run
  curves           learning curves of a training:  curves RUN [other=RUN] [out=FILE]
"""


#: The settings each command reads (``<command> --help`` lists them; every other key is ignored by it).
COMMAND_KEYS: dict[str, tuple[str, ...]] = {
    "run": ("model=<adapter>", "split=unseen_motions|unseen_scenes", "data=<tier>", "protocol=cpu|paper|smoke|...",
            "seed", "resume", "experiment=paper_table1|paper_table2", "workers", "trainer.*", "bootstrap.*",
            "joint_decision=val|fixed", "paths.data", "paths.runs"),
    "evaluate": ("MODEL (a run folder or <row>.model.pt)", "data=<dataset>", "subset=<subset>|all", "out=DIR",
                 "bootstrap.*", "joint_decision=val|fixed", "protocol.eval_batch_size", "paths.data", "paths.runs"),
    "submit": ("BUNDLE (submission.json + <split>.parquet)", "bootstrap.*", "paths.data", "paths.runs"),
    "generate": ("data=<tier>", "workers", "shard=k/n", "merge=true", "paths.data"),
    "verify": ("data=<tier>", "paths.data"),
    "make-split": ("data=<tier or imported dataset>", "split_version=1|2 (null: the tier's)", "paths.data"),
    "show": ("data=<tier>", "sample=<sample_id>", "out=DIR", "paths.data"),
    "export-official": ("data=<tier>", "out=DIR", "paths.data"),
    "import-official": ("DIR", "name=NAME", "protocol.image_size", "paths.data"),
    "ls": ("adapters|datasets|splits|protocols|experiments", "paths.data"),
    "validate": ("predictions=FILE", "model=...", "data=...", "split=...", "protocol=...", "subset=..."),
    "score": ("PREDICTIONS", "split=...", "subset=...", "data=... (read from the predictions' record when absent)",
              "out=FILE", "bootstrap.*", "paths.data"),
    "compare": ("PREDICTIONS_A", "other=PREDICTIONS_B", "split=...", "subset=...", "data=...", "bootstrap.*"),
    "tables": ("out=DIR (default: paths.leaderboards)", "paths.runs", "paths.leaderboards"),
    "profile": ("model=<adapter>", "size=cpu|paper|tiny", "profile.batch_size", "profile.steps", "profile.device"),
    "avoid": ("checkpoint=RUN", "model=<adapter>", "split=...", "data=<tier>", "avoid.*", "bootstrap.*", "out=DIR"),
    "predict": ("checkpoint=RUN", "video=FILE_OR_DIR", "out=DIR", "stride_frames"),
    "figures": ("checkpoint=RUN (or an evaluate folder)", "other=RUN", "out=DIR", "samples", "split=..."),
    "curves": ("RUN", "other=RUN", "out=FILE"),
}


def command_help(command: str) -> str:
    """``copilot-bench <command> --help``: its line of the usage, the settings it reads and where the rest is."""
    line = next((entry for entry in USAGE.splitlines() if entry.strip().startswith(f"{command} ")), command)
    keys = "\n".join(f"  {k}" for k in COMMAND_KEYS.get(command, ()))
    return (f"usage: copilot-bench {line.strip()}\n\nsettings it reads (key=value; every config key: "
            f"copilot-bench {command} --cfg job):\n{keys}\n")


def _require_launcher(name: str) -> None:
    """A launcher from an optional extra: name the extra instead of Hydra's missing-config error."""
    import importlib.util

    module, extra = OPTIONAL_LAUNCHERS[name]
    if importlib.util.find_spec(module) is None:
        raise BenchmarkError(f"hydra/launcher={name} needs the {extra!r} extra: pip install -e '.[{extra}]'")


def _check_experiment(args: Sequence[str]) -> None:
    """An experiment lists its own models and splits: a ``model=`` or ``split=`` beside it would be
    dropped silently, so it is refused."""
    chosen = {a.partition("=")[0]: a.partition("=")[2] for a in args if "=" in a}
    if chosen.get("experiment", "null") in ("null", ""):
        return
    clash = [k for k in ("model", "split") if k in chosen]
    if clash:
        raise BenchmarkError(f"experiment={chosen['experiment']} runs the models and splits it lists; "
                             f"drop {', '.join(f'{k}={chosen[k]}' for k in clash)} (or run without experiment=)")


def rewrite_overrides(args: Sequence[str]) -> list[str]:
    """Check config-group choices before Hydra sees them, so a typo gets "did you mean".

    ``model=<name>`` for an adapter that is registered (e.g. through an entry point) but has
    no YAML of its own becomes ``model.name=<name>`` on top of the default model config.
    """
    from benchmark.conf import searchpath_of

    out: list[str] = []
    searchpath = searchpath_of(args)
    for arg in args:
        key, sep, value = arg.partition("=")
        if key == "hydra/launcher" and value in OPTIONAL_LAUNCHERS:
            _require_launcher(value)
        if not sep or key not in GROUPS or key == "paths":
            out.append(arg)
            continue
        names = option_names(key, searchpath)
        if len(value) >= 2 and value[0] == value[-1] and value[0] in "'\"":   # Hydra's quoting, not the name
            value = value[1:-1]
        choices = value.split(",") if "," in value else [value]
        if key == "model":
            from benchmark.registry import list_adapters

            registered = set(list_adapters())
            missing = [c for c in choices if c not in names and c not in registered]
            if missing:
                raise unknown_name("model", missing[0], set(names) | registered)
            if all(c not in names for c in choices):
                out.append(f"model.name={value}")
                continue
            if any(c not in names for c in choices):
                raise BenchmarkError(f"model={value}: a sweep must list models that all have configs "
                                     f"({', '.join(names)})")
        elif key == "data":
            from benchmark.data.paths import imported_names, resolve_data_root

            missing = [c for c in choices if c not in names]
            if missing:
                given = [a.partition("=")[2] for a in args if a.startswith("paths.data=")]
                root = resolve_data_root(given[-1] if given else None)
                if all((root / c / "dataset.json").exists() for c in missing) and len(choices) == 1:
                    out.append(f"data.name={value}")  # an imported (native) dataset without a tier config
                    out.append("data.kind=native")
                    continue
                raise unknown_name("dataset", missing[0], [*names, *imported_names(root)])
        else:
            for c in choices:
                if c not in names and not (key == "experiment" and c == "null"):
                    raise unknown_name(key, c, names)
        out.append(arg)
    return out


def _cmd_run(cfg) -> None:
    from benchmark.train.experiments import run_command
    from benchmark.train.runner import is_rank_zero

    folders = list(run_command(cfg))
    if not folders:  # only an experiment can yield no run
        e = cfg.experiment
        raise BenchmarkError(f"experiment {e.name!r} ran nothing: it lists {len(e.runs)} run(s) and splits "
                             f"{list(e.splits)}; it needs at least one of each")
    if is_rank_zero():
        from benchmark.results.schema import RESULT_FILE, load_result
        from benchmark.results.summary import summary_lines

        for folder in folders:
            record = load_result(Path(folder) / RESULT_FILE)
            print(f"{record.run_id} ({record.counts['windows']} windows, 95 % intervals):")
            print("\n".join(f"  {line}" for line in summary_lines(record.metrics)))
        print(folders[-1])


def _cmd_generate(cfg) -> None:
    from benchmark.data.generate import generate_dataset, merge_shards
    from benchmark.data.paths import resolve_data_root
    from benchmark.sim.config import SynthConfig

    out_dir = resolve_data_root(cfg.paths.data) / cfg.data.name
    if cfg.merge:
        print(merge_shards(out_dir))
        return
    shard = _parse_shard(cfg.shard)
    from omegaconf import OmegaConf

    config = SynthConfig.from_dict(OmegaConf.to_container(cfg.data.generator, resolve=True))
    print(generate_dataset(config, out_dir, workers=int(cfg.workers), shard=shard))


def _parse_shard(value: object) -> tuple[int, int] | None:
    if value in (None, "", "null"):
        return None
    text = str(value)
    try:
        k, n = (int(x) for x in text.split("/"))
    except ValueError:
        raise BenchmarkError(f"shard={text!r} is not of the form k/n (e.g. shard=0/4)") from None
    if n < 1 or not 0 <= k < n:
        raise BenchmarkError(f"shard={text!r}: need 0 <= k < n and n >= 1")
    return k, n


def _open(cfg):
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root

    return open_dataset(resolve_data_root(cfg.paths.data) / cfg.data.name)


def _cmd_verify(cfg) -> None:
    from benchmark.data.format import open_dataset
    from benchmark.data.paths import resolve_data_root

    ds = open_dataset(resolve_data_root(cfg.paths.data) / cfg.data.name, verify=True)
    print(f"ok: {ds.path}: every file matches dataset.json and the last check "
          f"(labels sha256 {ds.labels_sha256[:12]}, frames sha256 {ds.frames_sha256[:12]})")


def _cmd_make_split(cfg) -> None:
    from benchmark.data.splits import read_split, write_split

    version = None if cfg.split_version is None else int(cfg.split_version)
    path = write_split(_open(cfg), version=version)
    print(f"wrote {path}: " + ", ".join(f"{k}={len(v)}" for k, v in read_split(path).subsets.items()))


def _cmd_show(cfg) -> None:
    from benchmark.data.show import show_sample

    if not cfg.sample:
        raise BenchmarkError("show needs sample=<sample_id> (see windows.parquet of the dataset)")
    for path in show_sample(_open(cfg), str(cfg.sample), Path(cfg.out or "figures/show")):
        print(path)


def _cmd_export(cfg) -> None:
    from benchmark.data.official import export_official

    if not cfg.out:
        raise BenchmarkError("export-official needs out=DIR")
    print(export_official(_open(cfg), Path(cfg.out)))


def _cmd_import(cfg) -> None:
    from benchmark.data.official import import_official
    from benchmark.data.paths import resolve_data_root
    from benchmark.locking import dataset_lock_file, folder_lock
    from benchmark.names import check_name

    if not cfg.source or not cfg.name:
        raise BenchmarkError("import-official needs a source folder and name=NAME: import-official DIR name=NAME")
    out_dir = resolve_data_root(cfg.paths.data) / check_name("name", cfg.name)
    with folder_lock(out_dir, what="dataset folder", lock_file=dataset_lock_file(out_dir)):
        print(import_official(Path(cfg.source), out_dir, name=str(cfg.name),
                              image_size=int(cfg.protocol.image_size)).path)


def _cmd_ls(cfg) -> None:
    from benchmark.listing import listing

    print(listing(str(cfg.what), cfg))


def _cmd_validate(cfg) -> None:
    from benchmark.validation import validate_command

    print(validate_command(cfg))


def _cmd_score(cfg) -> None:
    from benchmark.eval.rescore import score_command

    print(score_command(cfg))


def _cmd_compare(cfg) -> None:
    from benchmark.eval.rescore import compare_command

    print(compare_command(cfg))


def _cmd_tables(cfg) -> None:
    from benchmark.atomic import staged_folder
    from benchmark.avoid.report import publish_avoidance
    from benchmark.results.publish import collect_results, publish_results
    from benchmark.results.tables import build_tables

    runs = Path(cfg.paths.runs)
    board = Path(cfg.out) if cfg.out else Path(cfg.paths.leaderboards)
    new = collect_results([runs]) if runs.exists() else []    # a fresh clone has no runs/
    with staged_folder(board, what="tables") as staging:       # a failure leaves the board as it was
        publish_results(new, staging)
        written = [*build_tables(collect_results([staging]), staging), *publish_avoidance(runs, staging)]
    for path in written:
        print(board / path.relative_to(staging))


def _cmd_profile(cfg) -> None:
    import torch
    from omegaconf import OmegaConf

    from benchmark.profiling import format_profile, profile_adapter

    model = OmegaConf.to_container(cfg.model, resolve=True)
    size = cfg.size or model.get("size") or cfg.protocol.size
    # The paper size is defined at the paper's resolution; other sizes use the protocol's.
    image_size = 224 if size == "paper" else int(cfg.protocol.image_size)
    requested = str(cfg.profile.device)
    devices = (["cpu", "cuda"] if torch.cuda.is_available() else ["cpu"]) if requested == "auto" else [requested]
    results = [profile_adapter(model["name"], size=size, views=model["views"], modality=model["modality"],
                               map=bool(model["map"]), image_size=image_size, batch_size=int(cfg.profile.batch_size),
                               steps=int(cfg.profile.steps), device=device, **(model.get("options") or {}))
               for device in devices]
    print(format_profile(results))


def _lazy(module: str, attr: str) -> Callable:
    def call(cfg) -> None:
        import importlib

        getattr(importlib.import_module(module), attr)(cfg)

    return call


COMMANDS: dict[str, Callable] = {
    "run": _cmd_run, "generate": _cmd_generate, "verify": _cmd_verify, "make-split": _cmd_make_split,
    "show": _cmd_show,
    "export-official": _cmd_export, "import-official": _cmd_import, "ls": _cmd_ls, "validate": _cmd_validate,
    "score": _cmd_score, "compare": _cmd_compare, "tables": _cmd_tables, "profile": _cmd_profile,
    "avoid": _lazy("benchmark.avoid.command", "avoid_command"),
    "predict": _lazy("benchmark.video.predict", "predict_command"),
    "figures": _lazy("benchmark.eval.figures", "figures_command"),
    "curves": _lazy("benchmark.train.curves", "curves_command"),
    "evaluate": _lazy("benchmark.eval.transfer", "evaluate_command"),
    "submit": _lazy("benchmark.eval.submission", "submit_command"),
}


_COMMAND_ENV = "COPILOT_BENCH_COMMAND"


def _fail(message: str) -> None:
    print(f"copilot-bench: error: {message}", file=sys.stderr)
    raise SystemExit(2)


#: errno values of a full disk, a quota or a file-size limit (``ulimit -f``, once SIGXFSZ is ignored).
_SPACE_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


def _os_error(exc: OSError) -> str:
    """A file system error (a read-only or full folder, a path under a file) as one line naming the path."""
    target = f"{exc.filename} -> {exc.filename2}" if exc.filename2 else str(exc.filename)
    return f"{exc.strerror or type(exc).__name__}: {target}"


def main(argv: Sequence[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(USAGE)
        return
    command, rest = args[0], args[1:]
    relaunched = os.environ.get(_COMMAND_ENV)
    if relaunched and command not in COMMANDS and "=" in command:
        # A DDP worker that Lightning re-launched from sys.argv, which Hydra holds without the command.
        command, rest = relaunched, args
    os.environ[_COMMAND_ENV] = command
    import signal

    if hasattr(signal, "SIGXFSZ"):   # beyond `ulimit -f` a write fails with EFBIG (one line) instead of killing us
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    try:
        if command not in COMMANDS:
            raise unknown_name("command", command, COMMANDS)
        if any(a in ("-h", "--help") for a in rest):
            print(command_help(command))
            return
        if command in POSITIONAL and rest and "=" not in rest[0] and not rest[0].startswith("-"):
            key = POSITIONAL[command]
            twice = [a for a in rest[1:] if a.partition("=")[0] == key]
            if twice:
                raise BenchmarkError(f"{command} got {key} twice: {rest[0]} (the first argument) and {twice[0]}; "
                                     "give one")
            rest = [f"{key}={rest[0]}", *rest[1:]]
        _check_experiment(rest)
        if command in FOLLOW_PREDICTIONS:
            from benchmark.eval.rescore import follow_predictions

            rest = follow_predictions(rest)
        rest = check_overrides(rewrite_overrides(rest))
    except BenchmarkError as exc:
        _fail(str(exc))
    import hydra

    @hydra.main(config_path="conf", config_name="config", version_base="1.3")
    def _app(cfg) -> None:
        try:
            check_settings(cfg, command)
            retain_freed_memory()  # large evaluation batches stop page-faulting (benchmark.memory)
            COMMANDS[command](cfg)
        except BenchmarkError as exc:
            _fail(str(exc))
        except OSError as exc:
            if exc.errno in _SPACE_ERRORS:       # a full disk or a file-size limit: the user's to fix, one line
                _fail(f"{exc.strerror or 'no space left'}{f': {exc.filename}' if exc.filename else ''} "
                      f"(free some space, or raise the file-size limit: ulimit -f)")
            if exc.filename is None:  # not about a path the user gave: a bug, keep its traceback
                raise
            _fail(_os_error(exc))

    saved = sys.argv
    sys.argv = [saved[0] if saved else "copilot-bench", *rest]
    try:
        _app()
    finally:
        sys.argv = saved


if __name__ == "__main__":
    main()
