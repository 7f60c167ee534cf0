"""The seeded task samples that runs and searches draw: type-stratified or uniform."""

from __future__ import annotations

from mctsep.core.sampling import draw, stratified, uniform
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


# A split where one type holds 80% of the tasks, as fashion holds WebShop's goals.
SKEWED = [Task(id=f"{t}/{i}", goal="g", task_type=t, source="x", env="fake")
          for t, n in (("fashion", 80), ("garden", 10), ("grocery", 10)) for i in range(n)]


def test_a_uniform_sample_keeps_the_splits_proportions_where_stratified_evens_them() -> None:
    drawn = [t for s in range(20) for t in uniform(SKEWED, 30, seed=s)]
    assert 0.7 < sum(t.task_type == "fashion" for t in drawn) / len(drawn) < 0.9
    assert sum(t.task_type == "fashion" for t in stratified(SKEWED, 30, seed=0)) == 10


def test_a_uniform_sample_is_seeded_and_has_no_repeats() -> None:
    chosen = uniform(SKEWED, 30, seed="a")
    assert chosen == uniform(list(SKEWED), 30, seed="a") and len(set(chosen)) == 30
    assert uniform(SKEWED, 30, seed="b") != chosen
    assert uniform(SKEWED, None, seed=0) == SKEWED == uniform(SKEWED, 500, seed=0)


def test_draw_names_the_sample() -> None:
    assert draw(SKEWED, 7, 3, "uniform") == uniform(SKEWED, 7, 3)
    assert draw(SKEWED, 7, 3, "stratified") == stratified(SKEWED, 7, 3)
