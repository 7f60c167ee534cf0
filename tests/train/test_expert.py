"""Expert trajectories come from replaying walkthroughs on the environment."""

from __future__ import annotations

from mctsep.config import PolicyConfig
from mctsep.train.datasets import sft_rows
from mctsep.train.expert import expert_data, expert_trajectories, replayed_trajectory
from tests.search.fakes import TASK, FakeEnv


def test_expert_trajectories_carry_real_observations_and_candidates() -> None:
    (traj,) = expert_trajectories(FakeEnv(), [TASK])
    assert traj.actions == ("go a", "take key", "open door")
    assert traj.state.history[0] == ("go a", "You are in hall.")
    assert traj.candidates[0] == ("go a", "go b", "look")
    rows = sft_rows([traj], PolicyConfig())
    assert [r["completion"][0]["content"] for r in rows] == list(traj.actions)
    assert "go b" in rows[0]["prompt"][-1]["content"]  # the candidate list of that state


def test_a_plan_that_does_not_win_is_skipped() -> None:
    class Broken(FakeEnv):
        def expert(self):
            return ["go b"]

    assert expert_trajectories(Broken(), [TASK]) == []


def test_progress_is_told_after_every_task_won_or_not() -> None:
    class Broken(FakeEnv):
        def expert(self):
            return ["go b"]

    told: list[str] = []
    data = expert_data(Broken(), [TASK, TASK], on_task=lambda t: told.append(t.id))
    assert told == [TASK.id, TASK.id] and data.not_won == 2
    expert_data(FakeEnv(), [TASK], on_task=lambda t: told.append("won"))
    assert told[-1] == "won"


def test_archived_actions_replay_into_trajectories_with_their_source() -> None:
    env = FakeEnv()
    traj = replayed_trajectory(env, TASK, ["go a", "take key", "open door"], source="rollout")
    assert traj is not None and traj.source == "rollout"
    assert traj.state.history[0] == ("go a", "You are in hall.")
    assert replayed_trajectory(env, TASK, ["go a", "take key"]) is None  # does not win

