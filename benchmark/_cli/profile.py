"""`copilot-bench profile`: parameters, FLOPs, latency."""
from __future__ import annotations

#: What it does, and the settings it reads (``profile --help``).
SUMMARY = 'parameters, FLOPs, latency'
#: A typical command line (shown in the usage beside the summary).
EXAMPLE = 'profile model=<adapter> [size=cpu|paper]'
KEYS: tuple[str, ...] = ('model=<adapter>', 'size=cpu|paper|tiny', 'profile.batch_size', 'profile.steps',
                         'profile.device')


def main(cfg) -> None:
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
