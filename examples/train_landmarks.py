"""Train a small CNN to find the 68 iBUG landmarks on Mimika faces, on the CPU, and report
its NME on identities it never saw (the data set's validation split is by identity).

    run-pipeline examples/landmarks500.yaml          # 500 samples, 48x48 (a while)
    python examples/train_landmarks.py outputs/landmarks500 --minutes 4

Needs the ``torch`` extra (``pip install -e '.[torch]'``). NME here is the mean distance
between predicted and true landmarks divided by the inter-ocular distance (outer eye
corners, iBUG points 36 and 45), over every landmark: the usual 300-W measure. It shows
that the labels train something; it is no benchmark target.
"""

from __future__ import annotations

import argparse
import time

import torch
from torch import nn
from torch.utils.data import DataLoader

from pipeline.torch import MimikaDataset

OUTER_EYE_CORNERS = (36, 45)
"""iBUG 68 indices of the subject's right and left outer eye corners."""


def model() -> nn.Module:
    """Four conv blocks (each halving the image) and a linear head to 68 x 2 coordinates
    in [0, 1] of the image size."""
    blocks: list[nn.Module] = []
    channels = 3
    for width in (16, 32, 64, 96):
        blocks += [
            nn.Conv2d(channels, width, 3, padding=1),
            nn.BatchNorm2d(width),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(2),
        ]
        channels = width
    return nn.Sequential(
        *blocks, nn.AdaptiveAvgPool2d(2), nn.Flatten(), nn.Linear(channels * 4, 68 * 2)
    )


def nme(predicted: torch.Tensor, truth: torch.Tensor) -> torch.Tensor:
    """Per-sample NME of ``(N, 68, 2)`` pixel positions (inter-ocular normalised)."""
    right, left = OUTER_EYE_CORNERS
    ocular = (truth[:, right] - truth[:, left]).norm(dim=-1)
    return (predicted - truth).norm(dim=-1).mean(dim=-1) / ocular


def evaluate(net: nn.Module, loader: DataLoader, size: float) -> float:
    net.eval()
    errors = []
    with torch.no_grad():
        for batch in loader:
            predicted = net(batch["image"]).view(-1, 68, 2) * size
            errors.append(nme(predicted, batch["landmarks"]))
    net.train()
    return float(torch.cat(errors).mean())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("job_dir", help="a rendered data set, e.g. outputs/landmarks500")
    parser.add_argument("--minutes", type=float, default=4.0, help="training time budget")
    parser.add_argument("--workers", type=int, default=1, help="DataLoader worker processes")
    args = parser.parse_args()
    torch.manual_seed(0)
    train = MimikaDataset(args.job_dir, "train", layers=("image",))
    val = MimikaDataset(args.job_dir, "val", layers=("image",))
    size = float(train[0]["image"].shape[-1])
    # The images are few and small: decode them once (through DataLoader workers), then
    # train from memory in random minibatches.
    load = dict(batch_size=64, num_workers=args.workers)
    batches = list(DataLoader(train, **load))
    images = torch.cat([b["image"] for b in batches])
    points = torch.cat([b["landmarks"] for b in batches]) / size
    val_loader = list(DataLoader(val, **load))
    people = [len({x["identity"] for x in d.labels}) for d in (train, val)]
    print(f"train: {len(train)} samples of {people[0]} people; val: {len(val)} of {people[1]}")
    net = model()
    optimiser = torch.optim.AdamW(net.parameters(), lr=3e-3, weight_decay=1e-4)
    started, step = time.perf_counter(), 0
    while time.perf_counter() - started < args.minutes * 60:
        pick = torch.randint(len(images), (64,))
        # Brightness jitter: the light's rotation varies the exposure.
        image = images[pick] * (0.8 + 0.4 * torch.rand(len(pick), 1, 1, 1))
        loss = nn.functional.smooth_l1_loss(net(image).view(-1, 68, 2), points[pick], beta=0.01)
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        step += 1
        if step % 500 == 0:
            seconds = time.perf_counter() - started
            print(f"step {step}: loss {loss.item():.5f}, {seconds:.0f} s")
    print(f"{step} steps in {time.perf_counter() - started:.0f} s")
    # What the labels taught, against the mean training shape placed on every face.
    mean_shape = points.mean(dim=0, keepdim=True) * size
    truth = torch.cat([b["landmarks"] for b in val_loader])
    baseline = float(nme(mean_shape.expand_as(truth), truth).mean())
    print(f"NME on unseen identities: {evaluate(net, val_loader, size):.4f}")
    print(f"(the mean training shape on every face: {baseline:.4f})")


if __name__ == "__main__":
    main()
