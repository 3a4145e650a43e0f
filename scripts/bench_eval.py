"""Evaluation speed against training speed, in ONE process on the real loader (issue targets:
evaluation at least 3x training's windows per second).

For one adapter (random weights at the protocol's size; speed does not depend on the weights):
training windows/s (loader + forward + backward + AdamW step, the protocol's batch size), and
``eval.evaluate.predict`` windows/s on the same number of test windows at the evaluation batch size
(loader, forward, output check, map softmax, KL terms and the float16 maps file), plus where
predict's time goes (one extra predict under cProfile, by function). As the CLI does, freed memory
is kept in the process (``benchmark.memory``; ``--default-malloc`` leaves glibc's default). Repeats alternate the
measurements and the median is reported. ``--cpu-time`` times this process's own CPU time, which
with one thread does not count a neighbour's share of a shared machine.

    OMP_NUM_THREADS=1 .venv/bin/python scripts/bench_eval.py --model copilot_4d_stv_full --windows 64 \\
        --repeats 3 --cpu-time
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import torch  # noqa: E402
from torch.utils.data import DataLoader, Subset  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--model", default="copilot_4d_stv_full")
    parser.add_argument("--views", default=None)
    parser.add_argument("--data", default="synth_small")
    parser.add_argument("--windows", type=int, default=256)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cpu-time", action="store_true", help="time.process_time instead of the wall clock")
    parser.add_argument("--default-malloc", action="store_true",
                        help="leave glibc's allocator as it is (the CLI calls benchmark.memory.retain_freed_memory)")
    args = parser.parse_args()
    clock = time.process_time if args.cpu_time else time.perf_counter
    from benchmark.memory import retain_freed_memory

    retained = False if args.default_malloc else retain_freed_memory()

    from hydra import compose, initialize_config_module

    from benchmark.eval.context import DataSpec, LoaderSettings, build_adapter_for, prepare_data, window_dataset
    from benchmark.eval.evaluate import predict
    from benchmark.train.losses import collision_loss

    overrides = [f"model={args.model}", f"data={args.data}", *([f"model.views={args.views}"] if args.views else [])]
    with initialize_config_module("benchmark.conf", version_base="1.3"):
        cfg = compose("config", overrides=overrides)
    context = prepare_data(DataSpec.of(cfg))
    torch.manual_seed(0)
    adapter = build_adapter_for(cfg)
    train = Subset(window_dataset(context, "train", adapter, LoaderSettings.of(cfg)), range(args.windows))
    test = Subset(window_dataset(context, "test_unseen_scenes", adapter, LoaderSettings.of(cfg)), range(args.windows))
    optimizer = torch.optim.AdamW(adapter.parameters(), lr=1e-4)
    batch, eval_batch = int(cfg.protocol.batch_size), int(cfg.protocol.eval_batch_size)

    def train_rate() -> float:
        adapter.train()
        started = clock()
        for item in DataLoader(train, batch_size=batch, shuffle=True, generator=torch.Generator().manual_seed(0)):
            loss = collision_loss(adapter(item["frames"]), item).total
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        return args.windows / (clock() - started)

    def eval_rate() -> float:
        with tempfile.TemporaryDirectory() as tmp:
            loader = DataLoader(test, batch_size=eval_batch)
            started = clock()
            predict(adapter, loader, maps_path=Path(tmp) / "maps.npy" if adapter.predicts_map else None)
            return args.windows / (clock() - started)

    def forward_rate() -> float:
        frames = [test[i]["frames"] for i in range(eval_batch)]
        x = torch.stack(frames)
        adapter.eval()
        with torch.no_grad():
            adapter(x)
            started = clock()
            for _ in range(max(1, args.windows // eval_batch // 2)):
                adapter(x)
        return eval_batch * max(1, args.windows // eval_batch // 2) / (clock() - started)

    rates: dict[str, list[float]] = {"train": [], "evaluate": [], "forward": []}
    for _ in range(args.repeats):
        rates["train"].append(train_rate())
        rates["evaluate"].append(eval_rate())
        rates["forward"].append(forward_rate())
    med = {k: statistics.median(v) for k, v in rates.items()}
    timing = "process CPU time" if args.cpu_time else "wall clock"
    print(f"{args.model} ({cfg.protocol.name}, {args.windows} windows, torch threads {torch.get_num_threads()}, "
          f"{timing}, median of {args.repeats}, "
          f"freed memory {'retained' if retained else 'returned (glibc default)'}):")
    print(f"  training   {med['train']:7.1f} windows/s (batch {batch})")
    print(f"  evaluation {med['evaluate']:7.1f} windows/s (batch {eval_batch}) "
          f"= {med['evaluate'] / med['train']:.2f}x training")
    print(f"  forward    {med['forward']:7.1f} windows/s (no loader, no maps) "
          f"= {med['forward'] / med['train']:.2f}x training")
    print("  where predict's time goes (cProfile, share of predict):")
    for part, share in predict_profile(eval_rate, clock, type(adapter)).items():
        print(f"    {part:<34} {share:6.1%}")


def predict_profile(run, clock, adapter_cls: type) -> dict[str, float]:
    """Cumulative time of the stages of one ``predict`` call, as shares of it, by the functions that do them."""
    import cProfile
    import pstats

    profiler = cProfile.Profile(clock)
    profiler.runcall(run)
    stats = pstats.Stats(profiler).stats  # (file, line, name) -> (calls, primitive calls, own, cumulative, callers)
    code = adapter_cls.forward.__code__
    forward = (code.co_filename, code.co_name, code.co_firstlineno)
    stages = {"loader (items, collate)": ("dataloader.py", "__next__", None), "adapter forward": forward,
              "output check (validate_output)": ("contract.py", "validate_output", None),
              "map softmax (map_probs)": ("contract.py", "map_probs", None),
              "KL terms (kl_terms)": ("kl.py", "kl_terms", None)}

    def cumulative(file: str, name: str, line: int | None) -> float:
        """One function's cumulative time (``line`` tells apart same-named methods of one file)."""
        return sum(v[3] for (f, first, n), v in stats.items()
                   if f.endswith(file) and n == name and line in (None, first))

    total = cumulative("evaluate.py", "predict", None)
    shares = {part: cumulative(*where) / total for part, where in stages.items()}
    shares["the rest (probabilities, maps file, loop)"] = 1 - sum(shares.values())
    return shares


if __name__ == "__main__":
    main()
