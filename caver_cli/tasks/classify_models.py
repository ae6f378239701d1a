"""The material classifiers of paper section 4.2 as torch modules, batched over independent runs.

* ``vision``: an MLP on the five visual components (prepared by ``classify.VisionInput``).
* ``audio``: a small 1-D CNN over frames on the (96, frames) MFCC + chroma + log-mel features,
  pooled over each third of the clip.
* ``audiovisual``: both encoders, their latents concatenated into one linear head, trained jointly.
  It starts from the two unimodal networks trained on the same samples (their encoders, and a head
  whose logits are the mean of theirs) and is then fine-tuned as one network, with modality dropout
  (:func:`modality_masks`). Trained from scratch through the joint head alone, it leaned on whichever
  modality separated the training samples first and scored below vision-only on held-out strikes;
  starting from both encoders it scored above both at every k of that first validation (it still
  falls short of the better unimodal model in a few of the cells measured since; docs/classify.md).
  When it predicts, the vision latent of a look unlike the training looks is scaled down
  (``classify.Trained.vision_weight``), so that audio decides where vision is extrapolating.

A learning curve trains the same model on many random orders of the samples (the paper's 20 runs).
Those trainings are independent, so every layer here holds ``R`` copies of its weights (one per run)
and one forward pass runs all of them as batched matrix products. Each copy is initialised from its
own seed, the loss is the sum of the runs' losses and AdamW is elementwise, so run ``r`` trains as it
would alone (``tests/test_classify_models.py`` checks this); batching only removes the per-run Python
overhead, which dominates models this small. A saved classifier is the same network with ``R = 1``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch
from torch import nn

KINDS = ("audiovisual", "audio", "vision")
"""The three classifiers, in the order the reports list them."""


@dataclass(frozen=True)
class NetSettings:
    """Sizes and training schedule of the classifiers (one value for every kind and every k)."""

    vision_hidden: int  # width of the vision MLP's hidden layer
    vision_latent: int  # width of the vision latent (what the audiovisual head sees of vision)
    audio_channels: int  # channels of the audio CNN's two convolutions (kernel 3 over frames)
    audio_latent: int  # width of the audio latent
    epochs: int  # full-batch AdamW steps of the vision and audio networks (fixed: no data is held out)
    fusion_epochs: int  # steps of the joint fine-tuning of the audiovisual network
    learning_rate: float
    weight_decay: float  # AdamW's decoupled weight decay
    modality_dropout: float  # audiovisual: probability that a training sample loses one latent (ModDrop)
    novelty_alpha: float  # audiovisual: a look less typical than this (conformal p-value) counts in proportion
    threads: int  # torch and BLAS threads while training: fixed, so results do not depend on the machine

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


#: chosen on validation strikes, never the test sets (docs/classify.md)
SETTINGS = NetSettings(vision_hidden=64, vision_latent=32, audio_channels=32, audio_latent=32, epochs=150,
                       fusion_epochs=150, learning_rate=3e-3, weight_decay=1e-2, modality_dropout=0.25,
                       novelty_alpha=0.1, threads=1)


@contextmanager
def deterministic(threads: int) -> Iterator[None]:
    """Deterministic torch kernels and a fixed thread count (torch and numpy's BLAS) while inside; the
    caller's settings after. One thread is also the fast choice: these matrices are so small that
    handing work to a second thread costs more than it saves (30x more on a busy 2-core machine)."""
    from threadpoolctl import threadpool_limits

    previous_threads = torch.get_num_threads()
    previous_mode = torch.get_deterministic_debug_mode()
    torch.set_num_threads(threads)
    # the same switch as torch.use_deterministic_algorithms(True), without its import of torch._inductor
    # (seconds) for a torch.compile setting this eager code does not use
    torch.set_deterministic_debug_mode("error")
    try:
        with threadpool_limits(limits=threads, user_api="blas"):
            yield
    finally:
        torch.set_deterministic_debug_mode(previous_mode)
        torch.set_num_threads(previous_threads)


def _uniform(shape: Sequence[int], bound: float, generators: Sequence[torch.Generator]) -> torch.Tensor:
    """One U(-bound, bound) block per run, each drawn from that run's generator."""
    out = torch.empty(len(generators), *shape)
    for r, gen in enumerate(generators):
        out[r].uniform_(-bound, bound, generator=gen)
    return out


class RunLinear(nn.Module):
    """``R`` independent linear layers: (R, N, n_in) -> (R, N, n_out), PyTorch's default initialisation."""

    def __init__(self, n_in: int, n_out: int, generators: Sequence[torch.Generator]) -> None:
        super().__init__()
        bound = 1.0 / math.sqrt(max(1, n_in))
        self.weight = nn.Parameter(_uniform((n_in, n_out), bound, generators))
        self.bias = nn.Parameter(_uniform((1, n_out), bound, generators))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


def frame_windows(x: torch.Tensor, kernel: int, stride: int) -> torch.Tensor:
    """im2col over frames, channels last: (R, N, T, C) -> (R, N, ceil(T / stride), kernel * C), the
    zero-padded ("same") window of ``kernel`` frames around every ``stride``-th frame."""
    frames = x.shape[2]
    half = kernel // 2
    padded = nn.functional.pad(x, (0, 0, half, kernel - 1 - half))
    return torch.cat([padded[:, :, j:j + frames:stride] for j in range(kernel)], dim=3)


class RunConv1d(nn.Module):
    """``R`` independent 1-D convolutions over frames, applied to :func:`frame_windows` of their input:
    (R, N, T', kernel * C_in) -> (R, N, T', C_out). A convolution is then one batched matrix product,
    several times faster for inputs this small than a grouped convolution, forward and backward."""

    def __init__(self, c_in: int, c_out: int, kernel: int, generators: Sequence[torch.Generator]) -> None:
        super().__init__()
        self.linear = RunLinear(kernel * c_in, c_out, generators)  # fan-in kernel * c_in, as nn.Conv1d's

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        runs, n, frames, width = windows.shape
        return self.linear(windows.reshape(runs, n * frames, width)).reshape(runs, n, frames, -1)


class VisionEncoder(nn.Module):
    """MLP: prepared visual input (R, N, D) -> latent (R, N, vision_latent)."""

    def __init__(self, n_in: int, s: NetSettings, generators: Sequence[torch.Generator]) -> None:
        super().__init__()
        self.hidden = RunLinear(n_in, s.vision_hidden, generators)
        self.out = RunLinear(s.vision_hidden, s.vision_latent, generators)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.relu(self.out(torch.relu(self.hidden(x))))


class AudioEncoder(nn.Module):
    """CNN over frames: standardised features (R, N, channels, frames) -> latent (R, N, audio_latent).

    Two convolutions over frames (kernel 3; the first with stride 2, so the second sees ~40 ms of the
    5.8 ms frames) see the onset and the decay. Their output is averaged over each third of the clip
    (for the paper's 110 ms clip 4, 3 and 3 strided frames: the onset with the 10 ms before the peak,
    the early and the late decay), meant to let the latent compare how a band rang early with how it
    rang late: how fast a strike dies away, which sets metal and glass apart from plastic, wood and
    rubber whatever the strike's level. A single average over the whole clip keeps that only through
    the local differences the convolutions take. Within a third, where a resonance sits does not
    matter. Chosen on validation strikes (docs/classify.md). The stride halves the cost, which the
    first convolution (96 input channels) dominates. Its input windows depend on the features only,
    so they are cut once (:meth:`windows`) rather than in every training step.
    """

    KERNEL, STRIDE, SEGMENTS = 3, 2, 3

    def __init__(self, n_channels: int, s: NetSettings, generators: Sequence[torch.Generator]) -> None:
        super().__init__()
        self.conv1 = RunConv1d(n_channels, s.audio_channels, self.KERNEL, generators)
        self.conv2 = RunConv1d(s.audio_channels, s.audio_channels, self.KERNEL, generators)
        self.out = RunLinear(self.SEGMENTS * s.audio_channels, s.audio_latent, generators)

    @classmethod
    def min_frames(cls) -> int:
        """The fewest feature frames a clip may have: one frame for each third after the stride."""
        return cls.STRIDE * (cls.SEGMENTS - 1) + 1

    @classmethod
    def windows(cls, features: torch.Tensor) -> torch.Tensor:
        """The first convolution's input: (R, N, channels, frames) -> (R, N, frames', 3 * channels)."""
        if features.shape[3] < cls.min_frames():
            raise ValueError(f"the audio encoder needs at least {cls.min_frames()} frames, got {features.shape[3]}")
        return frame_windows(features.transpose(2, 3), cls.KERNEL, cls.STRIDE)

    def forward(self, windows: torch.Tensor) -> torch.Tensor:
        h = torch.relu(self.conv1(windows))
        h = torch.relu(self.conv2(frame_windows(h, self.KERNEL, 1)))
        thirds = torch.tensor_split(h, self.SEGMENTS, dim=2)
        return torch.relu(self.out(torch.cat([third.mean(dim=2) for third in thirds], dim=2)))


class MaterialNet(nn.Module):
    """One of the three classifiers for ``R`` runs: encoders of its modalities, latents concatenated, a
    linear head to ``n_classes`` logits."""

    def __init__(self, kind: str, *, vision_dim: int, audio_channels: int, n_classes: int, s: NetSettings,
                 seeds: Sequence[int]) -> None:
        super().__init__()
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}, not {kind!r}")
        generators = [torch.Generator().manual_seed(int(seed)) for seed in seeds]
        self.kind = kind
        self.vision = VisionEncoder(vision_dim, s, generators) if kind != "audio" else None
        self.audio = AudioEncoder(audio_channels, s, generators) if kind != "vision" else None
        latent = (s.vision_latent if self.vision else 0) + (s.audio_latent if self.audio else 0)
        self.head = RunLinear(latent, n_classes, generators)

    def forward(self, vision: torch.Tensor | None, audio_windows: torch.Tensor | None,
                keep: tuple[torch.Tensor, torch.Tensor] | None = None) -> torch.Tensor:
        """Logits (R, N, K) from the vision input (R, N, D) and ``AudioEncoder.windows`` of the audio
        features (each only if this kind uses it). ``keep``: (R, N, 1) factors in [0, 1] of the vision
        and the audio latent (0/1 masks while training the audiovisual network with modality dropout;
        the vision weight of a novel look when predicting)."""
        parts = []
        if self.vision is not None:
            parts.append(self.vision(vision))
        if self.audio is not None:
            parts.append(self.audio(audio_windows))
        if keep is not None:
            parts = [part * mask for part, mask in zip(parts, keep)]
        return self.head(torch.cat(parts, dim=2))


def modality_masks(generators: Sequence[torch.Generator], n: int, p: float) -> tuple[torch.Tensor, torch.Tensor]:
    """ModDrop (Neverova et al., IEEE TPAMI 2016) for one training step: each sample loses its vision
    latent with probability ``p`` or else its audio latent with probability ``p``, never both, so the
    joint head learns to decide from either modality alone as well as from both. One generator per
    run, so a run's masks do not depend on the others."""
    u = torch.stack([torch.rand(n, generator=g) for g in generators])[..., None]
    return (u >= p).float(), (u < 1.0 - p).float()


def weighted_loss(logits: torch.Tensor, targets: torch.Tensor, class_weights: torch.Tensor) -> torch.Tensor:
    """Sum over runs of each run's class-weighted mean cross-entropy (torch's ``weight=`` convention).

    logits (R, N, K), targets (R, N) int64, class_weights (R, K).
    """
    nll = -torch.log_softmax(logits, dim=2).gather(2, targets[..., None])[..., 0]
    w = class_weights.gather(1, targets)
    return ((w * nll).sum(dim=1) / w.sum(dim=1)).sum()


def balanced_class_weights(targets: torch.Tensor, n_classes: int) -> torch.Tensor:
    """(R, K) weights n / (m * count_c) for the m classes each run's training set holds (0 for absent
    classes), so every class present counts equally in the loss: the loss of class-balanced accuracy."""
    counts = torch.zeros(targets.shape[0], n_classes).scatter_add_(1, targets, torch.ones(targets.shape))
    present = (counts > 0).sum(dim=1, keepdim=True)
    return torch.where(counts > 0, targets.shape[1] / (present * counts.clamp(min=1)), torch.zeros(()))


def fuse(vision_net: MaterialNet, audio_net: MaterialNet, *, n_classes: int, s: NetSettings,
         seeds: Sequence[int]) -> MaterialNet:
    """An audiovisual network that starts as the two trained unimodal ones: their encoders (copied),
    and a head on the concatenated latents whose logits are the mean of their heads' logits."""
    net = MaterialNet("audiovisual", vision_dim=vision_net.vision.hidden.weight.shape[1],
                      audio_channels=audio_net.audio.conv1.linear.weight.shape[1] // AudioEncoder.KERNEL,
                      n_classes=n_classes, s=s, seeds=seeds)
    with torch.no_grad():
        net.vision.load_state_dict(vision_net.vision.state_dict())
        net.audio.load_state_dict(audio_net.audio.state_dict())
        net.head.weight.copy_(0.5 * torch.cat([vision_net.head.weight, audio_net.head.weight], dim=1))
        net.head.bias.copy_(0.5 * (vision_net.head.bias + audio_net.head.bias))
    return net


def _train(net: MaterialNet, vision: torch.Tensor | None, windows: torch.Tensor | None, targets: torch.Tensor,
           *, epochs: int, s: NetSettings, masks: Sequence[torch.Generator] | None = None) -> MaterialNet:
    """Full-batch AdamW on the class-weighted loss; ``masks``: ModDrop generators (audiovisual)."""
    weights = balanced_class_weights(targets, net.head.weight.shape[2])
    optimiser = torch.optim.AdamW(net.parameters(), lr=s.learning_rate, weight_decay=s.weight_decay)
    net.train()
    for _ in range(epochs):
        optimiser.zero_grad(set_to_none=True)
        keep = modality_masks(masks, targets.shape[1], s.modality_dropout) if masks else None
        weighted_loss(net(vision, windows, keep), targets, weights).backward()
        optimiser.step()
    net.eval()
    return net


def fit(vision: torch.Tensor, audio: torch.Tensor, targets: torch.Tensor, *, n_classes: int,
        seeds: Sequence[int], s: NetSettings = SETTINGS) -> dict[str, MaterialNet]:
    """The three classifiers for every run, all runs at once: vision and audio from their seeded
    initialisations (``s.epochs`` steps), then the audiovisual network from them (:func:`fuse`),
    fine-tuned jointly for ``s.fusion_epochs`` steps with modality dropout.

    vision (R, N, D) and audio (R, N, channels, frames) float32, targets (R, N) int64 class indices,
    ``seeds`` one per run.
    """
    def derived(stream: int) -> list[int]:
        return [int(np.random.SeedSequence([int(seed), stream]).generate_state(1)[0]) for seed in seeds]

    with deterministic(s.threads):
        windows = AudioEncoder.windows(audio)
        vision_net = _train(MaterialNet("vision", vision_dim=vision.shape[2], audio_channels=0, n_classes=n_classes,
                                        s=s, seeds=derived(1)), vision, None, targets, epochs=s.epochs, s=s)
        audio_net = _train(MaterialNet("audio", vision_dim=0, audio_channels=audio.shape[2], n_classes=n_classes,
                                       s=s, seeds=derived(2)), None, windows, targets, epochs=s.epochs, s=s)
        joint = fuse(vision_net, audio_net, n_classes=n_classes, s=s, seeds=derived(3))
        masks = [torch.Generator().manual_seed(seed) for seed in derived(4)]
        joint = _train(joint, vision, windows, targets, epochs=s.fusion_epochs, s=s, masks=masks)
    return {"audiovisual": joint, "audio": audio_net, "vision": vision_net}


def probabilities(net: MaterialNet, vision: torch.Tensor | None, audio: torch.Tensor | None, *,
                  vision_weight: torch.Tensor | None = None, threads: int = SETTINGS.threads) -> torch.Tensor:
    """Class probabilities (R, N, K) of a trained network; ``vision_weight`` (R, N): the audiovisual
    network's factor on each strike's vision latent (``Trained.vision_weight``), 1 if not given."""
    with deterministic(threads), torch.no_grad():
        windows = AudioEncoder.windows(audio) if audio is not None else None
        keep = None
        if vision_weight is not None:
            weight = vision_weight[..., None]
            keep = (weight, torch.ones_like(weight))
        return torch.softmax(net(vision, windows, keep), dim=2)
