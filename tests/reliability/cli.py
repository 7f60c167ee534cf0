"""``python -m tests.reliability.cli ARGS``: the real ``mctsep`` command line, with the test
environments registered as a plug-in environment would be: ``fake`` (the door world of
tests/search/fakes.py) and ``fake_lost``, whose expert plan walks into the pit (so that
``envs expert`` has a failure to report)."""

from __future__ import annotations

from mctsep.cli.app import main
from mctsep.envs.registry import EnvSpec, register
from tests.search.fakes import FakeEnv, FakeTasks


class LostEnv(FakeEnv):
    def expert(self) -> list[str] | None:
        return ["go b"]


register(EnvSpec(name="fake_lost", tasks=lambda _data: FakeTasks(),
                 make=lambda max_steps: LostEnv(max_steps=max_steps),
                 task_types=("Pick&Place", "Heat&Place"), eval_split="test"))

if __name__ == "__main__":
    raise SystemExit(main())
