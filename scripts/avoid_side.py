"""Does a model's map point Algorithm 1 to the right side? An offline check of ``avoid``'s side choice.

``copilot-bench avoid`` turns away from the half of the root view's predicted map (newest frame)
with more mass (docs/avoid.md). On the positive windows of a subset whose *target* map has mass in
that frame, this script counts how often the predicted map's heavier half is the target's, next to
what a side-blind rule gets (always the tie's turn, left): a model that fires on time but picks
sides no better than that cannot avoid more than a coin would. Val by default, the subset where
avoid's settings may be chosen:

    .venv/bin/python scripts/avoid_side.py \\
        --checkpoint leaderboards/synth_small/cpu/results/time2col-root-rgb-map.model.pt [--subset val]
"""
from __future__ import annotations

import argparse
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from torch.utils.data import DataLoader, Subset  # noqa: E402
from tqdm import tqdm  # noqa: E402

from benchmark.avoid.command import check_checkpoint_data  # noqa: E402
from benchmark.avoid.controller import check_model_for_avoid, heatmap_turn_sign  # noqa: E402
from benchmark.constants import ROOT_VIEW, SUBSETS  # noqa: E402
from benchmark.contract import call_adapter, map_probs  # noqa: E402
from benchmark.data.format import open_dataset  # noqa: E402
from benchmark.data.loader import WindowDataset  # noqa: E402
from benchmark.data.splits import split_for_dataset  # noqa: E402
from benchmark.errors import BenchmarkError  # noqa: E402
from benchmark.eval.checkpoint import load_model, resolve_checkpoint  # noqa: E402
from benchmark.eval.context import adapter_name  # noqa: E402


@dataclass(frozen=True, kw_only=True)
class SideAgreement:
    """Counts over the positive windows whose target map has mass in the root view's newest frame."""

    windows: int                 # such windows
    agree: int                   # the predicted map's heavier half is the target's
    target_left: int             # the target's heavier half is the left one (turn right)
    fired: int                   # of the windows, those where sigmoid(col_logit) >= threshold
    fired_agree: int             # ... and the side agrees: the turns the controller would get right

    @property
    def blind(self) -> int:
        """Windows a side-blind rule gets right: it always turns left (the controller's tie), right
        exactly when the target lies in the right half."""
        return self.windows - self.target_left


def side_agreement(adapter: torch.nn.Module, windows: WindowDataset, *, threshold: float = 0.5, batch: int = 32,
                   progress: bool = True) -> SideAgreement:
    """Score ``windows`` (its views must be ``adapter``'s) with the map Algorithm 1 reads."""
    root = list(windows.views).index(ROOT_VIEW)
    positives = np.flatnonzero(windows.targets()["col"] > 0).tolist()
    counts = dict(windows=0, agree=0, target_left=0, fired=0, fired_agree=0)
    with torch.inference_mode():
        for item in tqdm(DataLoader(Subset(windows, positives), batch_size=batch), desc="side", unit="batch",
                         disable=not progress):
            out = call_adapter(adapter, item["frames"])
            probs = map_probs(out.map_logits[:, root, -1]).numpy()
            fire = (torch.sigmoid(out.col_logit) >= threshold).tolist()
            targets, visible = item["map"][:, root, -1].numpy(), item["map_valid"][:, root, -1].tolist()
            for p, t, f, v in zip(probs, targets, fire, visible):
                if not v:          # no target in the newest frame: nothing to turn away from
                    continue
                target, right = heatmap_turn_sign(t), heatmap_turn_sign(p) == heatmap_turn_sign(t)
                counts["windows"] += 1
                counts["agree"] += right
                counts["target_left"] += target < 0
                counts["fired"] += f
                counts["fired_agree"] += f and right
    if not counts["windows"]:
        raise BenchmarkError(f"subset {windows.subset!r} has no positive window with a target in the root view's "
                             f"newest frame")
    return SideAgreement(**{k: int(v) for k, v in counts.items()})


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--checkpoint", type=Path, required=True, help="a run folder or model.pt")
    parser.add_argument("--data", type=Path, default=Path("data/synth_small"))
    parser.add_argument("--subset", default="val", help=f"one of {', '.join(SUBSETS)} (default val)")
    parser.add_argument("--threshold", type=float, default=0.5, help="avoid's gate on sigmoid(col_logit)")
    args = parser.parse_args()
    if args.subset not in SUBSETS:
        parser.error(f"unknown subset {args.subset!r}; valid: {', '.join(SUBSETS)}")
    if not 0 < args.threshold <= 1:
        parser.error(f"--threshold must be in (0, 1], got {args.threshold}")
    try:
        file = resolve_checkpoint(args.checkpoint)
        adapter, ckpt = load_model(file)
        check_model_for_avoid(adapter, adapter_name(ckpt["model"]))
        dataset = open_dataset(args.data)
        split = split_for_dataset(dataset)
        check_checkpoint_data(ckpt, dataset=dataset, split=split, path=file)
        windows = WindowDataset(dataset, split, args.subset, views=list(adapter.views), modality=adapter.modality)
        result = side_agreement(adapter, windows, threshold=args.threshold)
    except BenchmarkError as exc:
        parser.exit(2, f"error: {exc}\n")
    n = result.windows
    print(json.dumps({"checkpoint": str(file), "subset": args.subset, "threshold": args.threshold, **asdict(result),
                      "agree_share": round(result.agree / n, 4), "blind_share": round(result.blind / n, 4),
                      "fired_agree_share": round(result.fired_agree / max(result.fired, 1), 4)}, indent=1))


if __name__ == "__main__":
    main()
