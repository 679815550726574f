"""Mass evaluation without Ray: seeds split in order, held-out seeds past the 100 (a route's metrics
not depending on the routes beside it is tests/test_training_contract.py's)."""

from __future__ import annotations

import pytest

pytest.importorskip("stable_baselines3", reason="needs the [train] extra")

from linefollow_agents.distributed import heldout_seeds, split
from linefollow_agents.train_config import HELDOUT_SEEDS


def test_split_keeps_order_and_covers_every_seed_once():
    seeds = list(range(10, 21))
    for parts in (1, 2, 3, 4, 11, 50):
        chunks = split(seeds, parts)
        assert [s for c in chunks for s in c] == seeds and all(chunks)
        assert len(chunks) <= min(parts, len(seeds)) and max(map(len, chunks)) - min(map(len, chunks)) <= 3
    assert split([5], 8) == [[5]]


def test_heldout_seeds_extend_the_100_past_every_training_seed():
    assert list(heldout_seeds(100)) == list(HELDOUT_SEEDS) and list(heldout_seeds(3)) == list(HELDOUT_SEEDS[:3])
    many = heldout_seeds(5000)
    assert len(many) == 5000 and many[100] == HELDOUT_SEEDS[-1] + 1 and min(many) == HELDOUT_SEEDS.start
    for bad in (0, -1, True):
        with pytest.raises(ValueError, match="--heldout"):
            heldout_seeds(bad)
