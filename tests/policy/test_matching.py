from __future__ import annotations

import pytest

from mctsep.policy.matching import nearest_command

ADMISSIBLE = ["go to desk 1", "go to desk 2", "take mug 1 from desk 1", "look"]


def test_exact_command_up_to_case_spacing_and_period_is_not_a_mapping():
    match = nearest_command("  Go to  desk 1. ", ADMISSIBLE)
    assert match.command == "go to desk 1"
    assert not match.mapped
    assert match.score == 1.0


def test_free_text_maps_to_the_closest_command_and_says_so():
    match = nearest_command("take the mug 1 from desk 1", ADMISSIBLE)
    assert match.command == "take mug 1 from desk 1"
    assert match.mapped
    assert 0.5 < match.score < 1.0
    assert nearest_command("go to desk 2 please", ADMISSIBLE).command == "go to desk 2"


def test_no_admissible_commands_is_an_error():
    with pytest.raises(ValueError):
        nearest_command("look", [])
