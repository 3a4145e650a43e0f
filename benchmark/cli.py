"""`copilot-bench <command> [key=value ...]`: one entry point, Hydra underneath.

The first argument picks the command; everything after it is a Hydra override list, so
`-m` sweeps, `--cfg job` and config groups work for every command. Errors a user can
cause are printed as one line and exit with status 2.
"""
from __future__ import annotations

import errno
import os
import sys
from collections.abc import Sequence
from types import ModuleType

from benchmark._cli import COMMANDS, command_module
from benchmark.conf import option_names
from benchmark.errors import BenchmarkError, unknown_name
from benchmark.memory import retain_freed_memory
from benchmark.validation import GROUPS, check_overrides, check_settings

#: Launchers (benchmark/conf/hydra/launcher/) whose plugin is an optional extra: name -> (module, extra).
OPTIONAL_LAUNCHERS = {"slurm": ("hydra_plugins.hydra_submitit_launcher", "slurm")}


def _modules() -> dict[str, ModuleType]:
    return {name: command_module(name) for name in COMMANDS}


def usage() -> str:
    """``copilot-bench --help``: every command's summary and example, from its module."""
    lines = ["usage: copilot-bench <command> [key=value ...]", "", "commands:"]
    for name, module in _modules().items():
        text = f"{module.SUMMARY}:" if module.EXAMPLE else module.SUMMARY
        lines.append(f"  {name:<16} {text:<32} {module.EXAMPLE}".rstrip())
    return "\n".join(lines) + "\n"


def command_help(command: str) -> str:
    """``copilot-bench <command> --help``: its summary and example, the settings it reads and where the rest is."""
    module = command_module(command)
    keys = "\n".join(f"  {k}" for k in module.KEYS)
    example = f"\n  e.g. copilot-bench {module.EXAMPLE}" if module.EXAMPLE else ""
    return (f"usage: copilot-bench {command} [key=value ...]: {module.SUMMARY}{example}\n\nsettings it reads "
            f"(key=value; every config key: copilot-bench {command} --cfg job):\n{keys}\n")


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


_COMMAND_ENV = "COPILOT_BENCH_COMMAND"


def _check_arguments(command: str, args: list[str], positional: str | None) -> None:
    """Every argument is one ``key=value`` setting (a Hydra flag aside), each key given once: Hydra
    would keep the last of two silently, and a stray word fails there in several lines."""
    seen: dict[str, str] = {}
    for i, arg in enumerate(args):
        if arg.startswith(("-", "~")) or (i and args[i - 1].startswith("-")):   # a flag and its value; a deletion
            continue                                                             # (check_overrides refuses it)
        key, equals, _ = arg.partition("=")
        if not equals:
            takes = f"one {positional.upper()} first, then " if positional else ""
            raise BenchmarkError(f"{command}: unexpected argument {arg!r}; it takes {takes}settings as key=value "
                                 f"(`copilot-bench {command} --help`)")
        key = key.lstrip("+")
        if key in seen:
            raise BenchmarkError(f"{command}: {key} given twice ({seen[key]} and {arg}); give it once")
        seen[key] = arg


def _fail(message: str) -> None:
    print(f"copilot-bench: error: {message}", file=sys.stderr)
    raise SystemExit(2)


#: errno values of a full disk, a quota or a file-size limit (``ulimit -f``, once SIGXFSZ is ignored).
_SPACE_ERRORS = (errno.ENOSPC, errno.EDQUOT, errno.EFBIG)


#: The exit status of a process ended by SIGPIPE (128 + 13), as Unix tools report it.
_READER_GONE = 141


def _reader_gone() -> None:
    """The reader of our output stopped (``| head``): stop quietly, as Unix tools do, with no traceback.

    Standard output is pointed at /dev/null first, so the interpreter's final flush cannot fail again.
    """
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    raise SystemExit(_READER_GONE)


def _os_error(exc: OSError) -> str:
    """A file system error (a read-only or full folder, a path under a file) as one line naming the path."""
    target = f"{exc.filename} -> {exc.filename2}" if exc.filename2 else str(exc.filename)
    return f"{exc.strerror or type(exc).__name__}: {target}"


def main(argv: Sequence[str] | None = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help", "help"):
        print(usage())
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
        module = command_module(command)
        key = getattr(module, "POSITIONAL", None)
        if key and rest and "=" not in rest[0] and not rest[0].startswith("-"):
            twice = [a for a in rest[1:] if a.partition("=")[0] == key]
            if twice:
                raise BenchmarkError(f"{command} got {key} twice: {rest[0]} (the first argument) and {twice[0]}; "
                                     "give one")
            rest = [f"{key}={rest[0]}", *rest[1:]]
        _check_arguments(command, rest, key)
        _check_experiment(rest)
        if getattr(module, "FOLLOWS_PREDICTIONS", False):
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
            module.main(cfg)
        except BenchmarkError as exc:
            _fail(str(exc))
        except BrokenPipeError:
            _reader_gone()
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
