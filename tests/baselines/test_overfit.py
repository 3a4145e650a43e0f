"""A handful of random samples can be memorised: the production loss (docs/spec.md §2) falls clearly."""
import pytest
import torch

from benchmark.constants import NUM_FRAMES
from benchmark.registry import build_adapter
from benchmark.train.losses import collision_loss

S, N = 16, 4


@pytest.mark.parametrize("name", ["copilot_4d_stv_full", "copilot_4d_stv_div", "copilot_3d_st", "time2col"])
def test_overfits_a_few_samples(name):
    torch.manual_seed(0)
    options = {} if name == "time2col" else {"patch": 4}
    model = build_adapter(name, views=["pelvis", "head"], image_size=S, size="tiny", **options)
    # a per-sample brightness keeps samples apart after the backbone's global average pooling
    frames = 0.5 * torch.rand(N, 2, NUM_FRAMES, 3, S, S) + torch.linspace(0, 0.5, N).view(N, 1, 1, 1, 1, 1)
    col = torch.tensor([1.0, 0.0, 1.0, 0.0])
    joint = (torch.rand(N, 10) > 0.7).float()
    # one Gaussian blob per map, like the heatmap targets of docs/spec.md §2
    centre = torch.rand(N, 2, NUM_FRAMES, 2, 1, 1) * S
    yy, xx = torch.meshgrid(torch.arange(S), torch.arange(S), indexing="ij")
    target = torch.exp(-((yy - centre[..., 0, :, :]) ** 2 + (xx - centre[..., 1, :, :]) ** 2) / 8)
    target = target / target.flatten(-2).sum(-1)[..., None, None]
    batch = {"col": col, "joint": joint, "map": target, "map_valid": torch.ones(N, 2, NUM_FRAMES, dtype=torch.bool)}
    optim = torch.optim.Adam(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(40):
        optim.zero_grad()
        loss = collision_loss(model(frames), batch).total
        loss.backward()
        optim.step()
        losses.append(loss.item())
    assert losses[-1] < 0.5 * losses[0], losses[::8]
