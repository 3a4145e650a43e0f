"""The custom-adapter example in the README is real code: run it, build it, validate it."""
import re
from pathlib import Path

import pytest
import torch

from benchmark import registry
from benchmark.constants import NUM_FRAMES
from benchmark.contract import validate_output

DOC = Path(__file__).resolve().parents[2] / "README.md"


def example_code() -> str:
    match = re.search(r"<!-- example: custom adapter -->\s*```python\n(.*?)```", DOC.read_text(), re.S)
    assert match, "README.md lost its custom-adapter example"
    return match.group(1)


@pytest.mark.parametrize(("views", "modality", "map"), [("all", "rgb", True), ("root", "depth", False)])
def test_docs_example_builds_and_validates(monkeypatch, views, modality, map):
    monkeypatch.setattr(registry, "_REGISTRY", dict(registry._REGISTRY))
    code = example_code()
    exec(compile(code, str(DOC), "exec"), {"__name__": "docs_example"})
    model = registry.build_adapter("mean_color", views=views, modality=modality, map=map, image_size=16)
    channels = 3 if modality == "rgb" else 1
    out = model(torch.rand(2, len(model.views), NUM_FRAMES, channels, 16, 16))
    validate_output(out, adapter_name="mean_color", batch_size=2, num_views=len(model.views),
                    num_frames=NUM_FRAMES, image_size=16, expects_map=map)
