"""Mass evaluation's two promises without Ray: seeds split in order, and a route's metrics do not
depend on the routes evaluated beside it (what lets Ray workers reproduce the single-process run)."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3", reason="needs the [train] extra")

from linefollow_agents.distributed import heldout_seeds, split
from linefollow_agents.evaluate import evaluate_batch, resolve_policy
from linefollow_agents.train import HELDOUT_SEEDS


def test_split_keeps_order_and_covers_every_seed_once():
    seeds = list(range(10, 21))
    for parts in (1, 2, 3, 4, 11, 50):
        chunks = split(seeds, parts)
        assert [s for c in chunks for s in c] == seeds and all(chunks)
        assert len(chunks) <= min(parts, len(seeds)) and max(map(len, chunks)) - min(map(len, chunks)) <= 3
    assert split([5], 8) == [[5]]


def test_learned_policy_metrics_do_not_depend_on_the_batch():
    """Together, one at a time, or in another order: the same numbers, bit for bit (the PWM
    policy's continuous actions would show a last-bit difference of the network's sums)."""
    routes = ["route1", "route2"]  # the shortest routes: a PWM policy acts at every step, so this is a long test
    policy = resolve_policy("ppo_pwm")
    together = evaluate_batch(policy, routes)
    alone = [evaluate_batch(policy, [route])[0] for route in routes]
    assert together == alone == evaluate_batch(policy, routes[::-1])[::-1]


def test_heldout_seeds_extend_the_100_past_every_training_seed():
    assert list(heldout_seeds(100)) == list(HELDOUT_SEEDS) and list(heldout_seeds(3)) == list(HELDOUT_SEEDS[:3])
    many = heldout_seeds(5000)
    assert len(many) == 5000 and many[100] == HELDOUT_SEEDS[-1] + 1 and min(many) == HELDOUT_SEEDS.start
    for bad in (0, -1, True):
        with pytest.raises(ValueError, match="--heldout"):
            heldout_seeds(bad)
