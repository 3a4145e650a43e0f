"""`copilot-bench generate`: build a synthetic dataset."""
from __future__ import annotations

from benchmark.errors import BenchmarkError

#: What it does, and the settings it reads (``generate --help``).
SUMMARY = 'build a synthetic dataset'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'generate data=synth_small [workers=2] [shard=k/n] [merge=true]'
KEYS: tuple[str, ...] = ('data=<tier>', 'workers', 'shard=k/n', 'merge=true', 'paths.data')


def main(cfg) -> None:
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
