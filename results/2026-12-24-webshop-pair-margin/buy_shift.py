"""Where DPO's early purchase comes from: pi(Buy Now) on the product page, adapter by adapter.

    python results/2026-12-24-webshop-pair-margin/buy_shift.py EVAL NAME=ADAPTER...

EVAL is the SFT-on-B evaluation (its episodes). At every state of its won episodes where the
SFT-on-B agent clicked an option next (the goal still missing that option, since the episode
won), the environment is replayed to that state and each adapter's prior over the admissible
actions is computed: the mean pi(Buy Now), the mean pi of the option SFT on B clicked, and how
often Buy Now is the argmax (the premature purchase). States are split by how many options were
already clicked on the page. Needs $WEBSHOP_DATA; the run folder's config gives the policy.
"""

from __future__ import annotations

import collections
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "2026-12-19-webshop-cpu"))

from pair_kinds import kind  # noqa: E402

from mctsep.core.state import State  # noqa: E402
from mctsep.envs.registry import make_env, task_source  # noqa: E402
from mctsep.pipeline import load_config  # noqa: E402
from mctsep.policy.factory import make_policy  # noqa: E402

BUY = "click[buy now]"


def decision_points(eval_dir: Path) -> list[tuple[str, list[str], str, int]]:
    """(task id, actions before the choice, the option clicked there, options already clicked
    on the page) at every option click of the won episodes."""
    out = []
    for path in sorted((eval_dir / "episodes").glob("*.json")):
        episode = json.loads(path.read_text())
        if not episode["won"]:
            continue
        actions = episode["actions"]
        clicked = 0
        for j, action in enumerate(actions):
            if kind(action) == "open a result":
                clicked = 0
            elif kind(action) == "option":
                out.append((episode["task"], actions[:j], action, clicked))
                clicked += 1
    return out


def main(eval_dir: Path, adapters: dict[str, str]) -> None:
    run = eval_dir.parents[1]
    cfg = load_config(run)
    tasks = {t.id: t for t in task_source(cfg.env.name).tasks(cfg.loop.eval_split)}
    env = make_env(cfg.env.name, cfg.env.max_steps)
    states = []
    for task_id, before, option, clicked in decision_points(eval_dir):
        task = tasks[task_id]
        state = State(task.goal, env.reset(task))
        for action in before:
            state = state.child(action, env.step(action).observation)
        states.append((state, list(env.actions()), option, clicked))
    print(f"{len(states)} decision points (an option click next) in {eval_dir}'s won episodes\n")
    print("| adapter | options already clicked | states | mean pi(Buy Now) | mean pi(SFT's option) "
          "| Buy Now the argmax |\n|---|---|---|---|---|---|")
    for name, adapter in adapters.items():
        policy = make_policy(cfg.policy.model_copy(update={"adapter": adapter}))
        rows: dict[str, list[tuple[float, float, bool]]] = collections.defaultdict(list)
        for state, candidates, option, clicked in states:
            p = dict(zip(candidates, policy.prior(state, candidates), strict=True))
            best = max(p, key=p.__getitem__)
            group = "none" if clicked == 0 else "one or more"
            rows[group].append((p.get(BUY, 0.0), p[option], best == BUY))
        for group, values in sorted(rows.items()):
            n, argmax = len(values), sum(v[2] for v in values)
            print(f"| {name} | {group} | {n} | {sum(v[0] for v in values) / n:.3f} | "
                  f"{sum(v[1] for v in values) / n:.3f} | {argmax} ({argmax / n:.2f}) |")


if __name__ == "__main__":
    named = dict(arg.split("=", 1) for arg in sys.argv[2:])
    main(Path(sys.argv[1]), named)
