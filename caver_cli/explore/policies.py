"""Where to strike next: the curious policy of the paper (section 3.3) and its two baselines.

A policy is a small class with one ``select`` method (plus ``observe`` to learn what happened and
``state``/``restore`` so that a resumed run continues identically). To add one, subclass
:class:`Policy` and register it in :data:`POLICIES`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from caver_cli.memory import AudioVisualMemory
    from caver_cli.vision.candidates import Candidate


@dataclass
class Choice:
    """The point chosen for the next strike, its five visual components and (curious) its U(x)."""

    candidate: Candidate
    features: dict[str, np.ndarray]
    uncertainty: float | None = None
    index: int | None = None  # index among the capture's candidates (None: a point from elsewhere)


@dataclass
class Context:
    """What a policy may look at: the capture's candidates and their features, the memory, the objects
    the segmenter found, and this step's random stream. Never any ground truth."""

    candidates: list[Candidate]
    features: dict[str, np.ndarray]
    available: np.ndarray  # bool per candidate: not excluded by an earlier failed attempt
    memory: AudioVisualMemory
    objects: tuple[str, ...]
    rng: np.random.Generator
    random_point: Callable[[np.random.Generator], tuple[Candidate, dict[str, np.ndarray]]]


class Policy(ABC):
    """Base class: a policy keeps its own state across steps and reports it for resume."""

    name = "policy"

    def __init__(self) -> None:
        self.visited: list[str] = []
        self.order: list[str] = []

    @abstractmethod
    def select(self, ctx: Context) -> Choice:
        """The point to strike next."""

    def observe(self, choice: Choice, ok: bool) -> None:
        """A successful sample counts its object as visited in the current cycle."""
        if ok and choice.candidate.object not in self.visited:
            self.visited.append(choice.candidate.object)

    def new_scene(self) -> None:
        """The objects on the table changed: every cycle starts afresh."""
        self.visited, self.order = [], []

    def state(self) -> dict[str, Any]:
        return {"visited": list(self.visited), "order": list(self.order)}

    def restore(self, state: dict[str, Any]) -> None:
        self.visited = list(state.get("visited", []))
        self.order = list(state.get("order", []))

    # helpers shared by the cycling policies ------------------------------------------------
    def _eligible(self, ctx: Context) -> list[str]:
        """Detected objects not yet sampled in this cycle (a finished cycle starts a new one)."""
        with_points = {c.object for c, ok in zip(ctx.candidates, ctx.available) if ok}
        detected = [o for o in ctx.objects if o in with_points]
        left = [o for o in detected if o not in self.visited]
        if not left:
            self.visited = [o for o in self.visited if o not in detected]
            left = detected
        return left

    def _pick(self, ctx: Context, index: int, uncertainty: float | None = None) -> Choice:
        return Choice(candidate=ctx.candidates[index], index=index, uncertainty=uncertainty,
                      features={k: v[index] for k, v in ctx.features.items()})

    def _random_on(self, ctx: Context, obj: str) -> Choice:
        options = [i for i, c in enumerate(ctx.candidates) if c.object == obj and ctx.available[i]]
        return self._pick(ctx, int(ctx.rng.choice(options)))

    def _next_in_order(self, ctx: Context, eligible: list[str]) -> str:
        """The next object of a random cycle order, drawn when a cycle starts."""
        if not self.order or not any(o in eligible for o in self.order):
            self.order = [str(o) for o in ctx.rng.permutation(eligible)]
        return next(o for o in self.order if o in eligible)


class CuriousPolicy(Policy):
    """CAVER: argmax U(x) over candidates, under the cycling rule (every detected object is sampled
    before any is revisited). With an empty memory U is undefined: the first choice is a cycling one."""

    name = "curious"

    def select(self, ctx: Context) -> Choice:
        eligible = self._eligible(ctx)
        if not len(ctx.memory):
            return self._random_on(ctx, self._next_in_order(ctx, eligible))
        mask = np.array([c.object in eligible for c in ctx.candidates]) & ctx.available
        index = np.flatnonzero(mask)
        u = ctx.memory.uncertainty({k: v[index] for k, v in ctx.features.items()})
        best = int(index[int(np.argmax(u))])
        return self._pick(ctx, best, float(u.max()))


class CyclingPolicy(Policy):
    """Baseline: cycle through the objects in an arbitrary (random) order, a random point on each."""

    name = "cycling"

    def select(self, ctx: Context) -> Choice:
        eligible = self._eligible(ctx)
        return self._random_on(ctx, self._next_in_order(ctx, eligible))


class RandomPolicy(Policy):
    """Baseline: a uniformly random valid point of the point cloud."""

    name = "random"

    def select(self, ctx: Context) -> Choice:
        candidate, features = ctx.random_point(ctx.rng)
        return Choice(candidate=candidate, features=features)


POLICIES: dict[str, type[Policy]] = {p.name: p for p in (CuriousPolicy, RandomPolicy, CyclingPolicy)}


def check_strategy(name: str) -> None:
    """Refuse a strategy no policy implements (commands check before they create any file)."""
    from caver_cli.errors import ConfigError

    if name not in POLICIES:
        raise ConfigError(f"unknown strategy '{name}'", f"Strategies: {', '.join(POLICIES)}")


def make_policy(name: str) -> Policy:
    check_strategy(name)
    return POLICIES[name]()
