"""core.state: frames ride along outside equality, notes inside it; text states are as before."""

from __future__ import annotations

import numpy as np

from mctsep.core.state import State


def _frame(value: int) -> np.ndarray:
    return np.full((4, 4, 3), value, dtype=np.uint8)


def test_a_text_state_has_neither_notes_nor_frames() -> None:
    state = State("goal", "o0").child("a1", "o1").child("a2", "o2")
    assert state == State("goal", "o0", (("a1", "o1"), ("a2", "o2")))
    assert state.notes == () and state.frames == ()
    assert state.frame is None and state.note_at(0) is None
    assert repr(state) == ("State(goal='goal', observation='o0', history=(('a1', 'o1'), "
                           "('a2', 'o2')), notes=())")


def test_frames_are_kept_per_observation_but_not_compared() -> None:
    root = State("goal", "o0", frames=(_frame(0),))
    child = root.child("a1", "o1", frame=_frame(1))
    assert len(child.frames) == 2 and child.frame[0, 0, 0] == 1 and child.frame_at(0)[0, 0, 0] == 0
    other = State("goal", "o0", frames=(_frame(9),)).child("a1", "o1", frame=_frame(8))
    assert child == other and hash(child) == hash(other)
    assert {child: 1}[other] == 1


def test_notes_belong_to_actions_and_are_compared() -> None:
    root = State("goal", "o0")
    seen = root.child("a1", "o1", note="a red ball ahead")
    assert seen.notes == ("a red ball ahead",) and seen.note_at(0) == "a red ball ahead"
    assert seen != root.child("a1", "o1") and seen != root.child("a1", "o1", note="a wall")
    assert hash(seen) == hash(root.child("a1", "o1", note="a red ball ahead"))


def test_a_late_frame_or_note_pads_the_earlier_steps_with_none() -> None:
    state = State("goal", "o0").child("a1", "o1").child("a2", "o2", _frame(2), "n2")
    assert state.notes == (None, "n2")
    assert [f is None for f in state.frames] == [True, True, False]
    assert state.child("a3", "o3").notes == (None, "n2", None)
    assert len(state.child("a3", "o3").frames) == 4


def test_upto_cuts_history_notes_and_frames_alike() -> None:
    state = State("goal", "o0", frames=(_frame(0),))
    for i in range(1, 4):
        state = state.child(f"a{i}", f"o{i}", _frame(i), f"n{i}")
    two = state.upto(2)
    assert two.actions == ("a1", "a2") and two.notes == ("n1", "n2")
    assert [int(f[0, 0, 0]) for f in two.frames] == [0, 1, 2]
    assert State("goal", "o0").child("a1", "o1").upto(0) == State("goal", "o0")
