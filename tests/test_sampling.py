"""The seeded, type-stratified task sample that runs and searches draw."""

from __future__ import annotations

from mctsep.core.sampling import stratified
from mctsep.envs.base import Task

TYPES = ["Look-in-Light", "Pick&Place", "Heat&Place"]
# Grouped by type, as ALFWorld's splits are: the first 4 are all one type.
SPLIT = [Task(id=f"{t}/{i}", goal="g", task_type=t, source="x", env="fake")
         for t in TYPES for i in range(5)]


def test_every_type_is_drawn_before_any_type_twice() -> None:
    chosen = stratified(SPLIT, 4, seed=0)
    assert len(chosen) == len(set(chosen)) == 4
    assert {t.task_type for t in chosen[:3]} == set(TYPES)
    assert {t.task_type for t in SPLIT[:4]} == {"Look-in-Light"}


def test_the_sample_depends_on_the_seed_only() -> None:
    assert stratified(SPLIT, 6, seed="a") == stratified(list(SPLIT), 6, seed="a")
    assert any(stratified(SPLIT, 6, seed=s) != stratified(SPLIT, 6, seed="a") for s in range(5))


def test_asking_for_the_whole_split_or_more_returns_it() -> None:
    assert stratified(SPLIT, None, seed=0) == SPLIT
    assert stratified(SPLIT, 99, seed=0) == SPLIT
