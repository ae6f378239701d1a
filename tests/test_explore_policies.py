"""The three policies on synthetic candidates: argmax U under the cycling rule, cycling, random."""

from __future__ import annotations

import numpy as np

from caver_cli.config import load_config
from caver_cli.explore.policies import Context, CuriousPolicy, CyclingPolicy, RandomPolicy
from caver_cli.memory import AudioVisualMemory
from caver_cli.store import Sample
from caver_cli.vision.candidates import Candidate
from caver_cli.vision.features import COMPONENTS

OBJECTS = ("mug", "jar", "board")


def _candidates(rng, per_object=5):
    cands, feats = [], {k: [] for k in COMPONENTS}
    for k, obj in enumerate(OBJECTS):
        for _ in range(per_object):
            cands.append(Candidate(pixel=(int(rng.integers(320)), int(rng.integers(240))), point=rng.normal(size=3),
                                   normal=np.array([0, 0, 1.0]), object=obj, part="body"))
            for name in COMPONENTS:
                feats[name].append(rng.normal(loc=k, size=8))
    return cands, {k: np.array(v, np.float32) for k, v in feats.items()}


def _memory(features, rows):
    memory = AudioVisualMemory(load_config().memory, COMPONENTS)
    for i in rows:
        memory.add(Sample(ok=True, scene="s", scene_index=0, step=i, strategy="t", t_start=0, t_end=0,
                          visual={k: v[i] for k, v in features.items()}, mcep=np.zeros((3, 14), np.float32)))
    return memory


def _context(cands, feats, memory, seed=0, available=None):
    def random_point(rng):
        i = int(rng.integers(len(cands)))
        return cands[i], {k: v[i] for k, v in feats.items()}

    return Context(candidates=cands, features=feats,
                   available=np.ones(len(cands), bool) if available is None else available, memory=memory,
                   objects=OBJECTS, rng=np.random.default_rng(seed), random_point=random_point)


def test_curious_takes_the_most_uncertain_candidate_of_an_unvisited_object():
    rng = np.random.default_rng(0)
    cands, feats = _candidates(rng)
    memory = _memory(feats, [0, 5])  # one sample on the mug and one on the jar
    policy = CuriousPolicy()
    policy.visited = ["mug"]
    choice = policy.select(_context(cands, feats, memory))
    eligible = [i for i, c in enumerate(cands) if c.object != "mug"]
    u = memory.uncertainty({k: v[eligible] for k, v in feats.items()})
    assert choice.index == eligible[int(np.argmax(u))]
    assert choice.uncertainty == float(u.max())
    assert choice.candidate.object != "mug"


def test_curious_cycles_over_objects_before_revisiting():
    rng = np.random.default_rng(1)
    cands, feats = _candidates(rng)
    memory = _memory(feats, [0])
    policy = CuriousPolicy()
    seen = []
    for step in range(6):
        choice = policy.select(_context(cands, feats, memory, seed=step))
        policy.observe(choice, True)
        memory.add(Sample(ok=True, scene="s", scene_index=0, step=step, strategy="t", t_start=0, t_end=0,
                          visual=choice.features, mcep=np.zeros((3, 14), np.float32)))
        seen.append(choice.candidate.object)
    assert sorted(seen[:3]) == sorted(OBJECTS) and sorted(seen[3:]) == sorted(OBJECTS)


def test_failures_do_not_count_as_visits_and_excluded_points_are_skipped():
    rng = np.random.default_rng(2)
    cands, feats = _candidates(rng)
    memory = _memory(feats, [0])
    policy = CuriousPolicy()
    available = np.ones(len(cands), bool)
    first = policy.select(_context(cands, feats, memory, available=available))
    policy.observe(first, False)
    available[first.index] = False
    second = policy.select(_context(cands, feats, memory, available=available))
    assert second.index != first.index
    assert policy.visited == []


def test_empty_memory_starts_with_a_cycling_choice():
    rng = np.random.default_rng(3)
    cands, feats = _candidates(rng)
    empty = _memory(feats, [])
    choice = CuriousPolicy().select(_context(cands, feats, empty))
    assert choice.uncertainty is None and choice.index is not None


def test_cycling_visits_each_object_once_per_cycle_in_a_random_order():
    rng = np.random.default_rng(4)
    cands, feats = _candidates(rng)
    orders = set()
    for seed in range(6):
        policy, seen = CyclingPolicy(), []
        for step in range(6):
            choice = policy.select(_context(cands, feats, _memory(feats, []), seed=seed * 10 + step))
            policy.observe(choice, True)
            seen.append(choice.candidate.object)
        assert seen[:3] == seen[3:] and sorted(seen[:3]) == sorted(OBJECTS)
        orders.add(tuple(seen[:3]))
    assert len(orders) > 1


def test_random_takes_the_cloud_point_of_its_stream():
    """Random delegates to the uniform cloud sampler with the step's stream (no cycling, no memory)."""
    rng = np.random.default_rng(5)
    cands, feats = _candidates(rng)
    policy = RandomPolicy()
    for seed in range(5):
        ctx = _context(cands, feats, _memory(feats, [0]), seed=seed)
        expected, _ = ctx.random_point(np.random.default_rng(seed))
        choice = policy.select(ctx)
        assert choice.candidate is expected and choice.index is None and choice.uncertainty is None


def test_policy_state_round_trips():
    policy = CyclingPolicy()
    policy.visited, policy.order = ["jar"], ["jar", "mug", "board"]
    other = CyclingPolicy()
    other.restore(policy.state())
    assert other.visited == ["jar"] and other.order == ["jar", "mug", "board"]
