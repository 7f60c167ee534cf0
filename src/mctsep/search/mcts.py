"""MCTS-EP's search (paper, section 3.2), readable top to bottom.

One episode per task. At every move, ``simulations`` times: select down the tree by PUCT, ask the
self-critic whether the leaf is worth expanding, expand it with ``width`` children drawn from the
policy's prior, simulate greedily to a terminal state or the lookahead depth ``max_depth``, score
the final state with the outcome reward r_o (1 / 0.5 / 0), and back the discounted return up the
path. Then the move goes to the most visited child, and the tree below it is kept. The whole
tree, from the episode's first state, is what B and P are mined from (``search.extract``).

Only the ``Env`` and ``Policy`` protocols are used. Every node keeps an environment snapshot, so
moving around the tree is a restore, never a new engine or a replay.

A visual environment's frames go into the tree with the observations (``Node.frame``,
``Rollout.frames``: names of the pixels the tree holds, ``Tree.images``), and a
policy that describes what it sees (``policy.base.Describer``, a vision-language model) is asked
for its note on a state once, when an action is first taken from it: the note goes with the
action (``Node.note``, the rollout's notes), so every later state shows it in place of the
frame (paper, section 3.3). A text policy is never asked, and its trees are what they were.

The search is written as a generator (``MCTS.steps``) that yields each question for the model (an
``Ask``) and is sent the answer: ``MCTS.search`` answers them one by one with its policy
(``drive``), while ``search.lockstep`` advances several trees together and answers all their
pending questions in one batched call. Either way a tree sees the same answers in the same order,
so it is the same tree.
"""

from __future__ import annotations

import math
import random
import time
from collections.abc import Callable, Generator, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from mctsep.config import SearchConfig
from mctsep.core.state import State
from mctsep.envs.base import Env, IdleActions, Task
from mctsep.policy.base import Describer, GenerativePolicy, Policy, greedy
from mctsep.policy.memo import Memo
from mctsep.search.candidates import free_text_form, with_proposals
from mctsep.search.frames import first_frame
from mctsep.search.tree import ROOT, Node, Rollout, Tree

# --- the pure parts: selection score, child choice, backup ---------------------------------


def puct_score(child: Node, parent_visits: int, c_puct: float, form: str) -> float:
    """Q(s,a) + c_puct * pi(a|s) * U(N(s), N(s,a)); U as the paper writes it, or AlphaZero's."""
    if form == "paper":
        explore = math.sqrt(parent_visits / (1 + child.visits))
    else:
        explore = math.sqrt(parent_visits) / (1 + child.visits)
    return child.q + c_puct * child.prior * explore


def select_child(tree: Tree, index: int, c_puct: float, form: str) -> int:
    """The child with the highest PUCT score; the first (highest prior) wins ties."""
    node = tree.nodes[index]
    return max(
        node.children,
        key=lambda c: puct_score(tree.nodes[c], node.visits, c_puct, form),
    )


def best_move(tree: Tree, index: int) -> int | None:
    """The move actually taken: most visits, then highest Q, then highest prior."""
    children = [c for c in tree.nodes[index].children if tree.nodes[c].visits > 0]
    if not children:
        return None
    return max(children, key=lambda c: (tree.nodes[c].visits, tree.nodes[c].q,
                                        tree.nodes[c].prior))


def backup(
    tree: Tree,
    path: list[int],
    value: float,
    gamma: float,
    outcome: float | None = None,
    horizon: int | None = None,
) -> None:
    """The paper's backup, leaf to root, for one simulation's return ``value`` at the leaf.

    At each node s on the path (deepest first), with G the return arriving at s:
    N(s) += 1; V(s) += G; Q(parent(s), a) += (G - Q) / N(s); then G <- gamma * G for the parent.
    So V(s_t) gains gamma * r(s_{t+1}) and Q(s_t, a_t) moves toward the child's simulated value,
    as in the paper's equations; Q(s, a) ends up as the mean return seen from the child.

    With ``horizon`` (the absolute depth the simulation stopped at) each node also adds the
    undiscounted ``outcome`` r_o and G to its estimate under that horizon, so that P can compare
    siblings on estimates made alike (``search.extract``, pair_rule "comparable").
    """
    g = value
    for index in reversed(path):
        node = tree.nodes[index]
        node.visits += 1
        node.value_sum += g
        node.q += (g - node.q) / node.visits
        if horizon is not None:
            estimate = node.estimate(horizon)
            estimate.visits += 1
            estimate.outcome_sum += value if outcome is None else outcome
            estimate.return_sum += g
        g *= gamma


# --- questions for the model ------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Ask:
    """One question the search puts to the policy: the prior over ``candidates``, the greedy
    action among them, the self-critic's P(yes) (no candidates), free-text proposals for a
    page that takes text (``search.candidates``), or a describing policy's note on the state."""

    kind: Literal["prior", "act", "critic", "propose", "describe"]
    state: State
    candidates: tuple[str, ...] = ()


# A search in progress: yields questions, is sent their answers, returns the finished tree.
Steps = Generator[Ask, Any, Tree]


def answer(policy: Policy, ask: Ask) -> Any:
    if ask.kind == "prior":
        return list(policy.prior(ask.state, ask.candidates))
    if ask.kind == "act":
        return policy.act(ask.state, ask.candidates)
    if ask.kind == "propose":
        return list(policy.propose(ask.state))  # type: ignore[attr-defined]
    if ask.kind == "describe":
        return str(policy.describe(ask.state))  # type: ignore[attr-defined]
    return float(policy.critic(ask.state))


def drive(steps: Steps, policy: Policy) -> Tree:
    """Run a search to its end, answering each question with ``policy`` as it comes."""
    try:
        ask = next(steps)
        while True:
            ask = steps.send(answer(policy, ask))
    except StopIteration as finished:
        return finished.value


# --- the search -----------------------------------------------------------------------------


class MCTS:
    """Runs the search for one task at a time on one environment with one policy."""

    def __init__(
        self,
        env: Env,
        policy: Policy,
        config: SearchConfig,
        on_move: Callable[[Tree, int], None] | None = None,
    ) -> None:
        self.env = env
        self.policy = policy
        self.cfg = config
        self.on_move = on_move
        self._at: int | None = None  # which node's state the environment is in, if any
        self._rng = random.Random(config.seed)
        self.env_steps = 0
        self.policy_calls = 0
        self._memo: Memo | None = None
        # asked once: a Protocol isinstance check walks its methods, and candidates are built
        # at every step of every rollout
        self._writes = isinstance(policy, GenerativePolicy)
        self._describes = isinstance(policy, Describer)

    def search(self, task: Task) -> Tree:
        """The whole search of ``task``, each question answered by this search's policy."""
        return drive(self.steps(task), self.policy)

    def steps(self, task: Task) -> Steps:
        """The search of ``task`` as a generator of questions (module docstring)."""
        start = time.perf_counter()
        steps0, calls0 = self.env_steps, self.policy_calls
        self._rng = random.Random(f"{self.cfg.seed}:{task.id}")
        # the memo's states belong to this tree; hits count in the policy's stats
        self._memo = Memo(getattr(self.policy, "stats", None)) if self.cfg.memoise else None
        observation = self.env.reset(task)
        tree = Tree.new(task, observation, [], first_frame(self.env))
        tree.nodes[ROOT].candidates = yield from self._candidates(tree.state(ROOT))
        tree.snapshots[ROOT] = self.env.snapshot()
        self._at = ROOT
        move_root = ROOT
        for _ in range(self.cfg.max_moves):
            if tree.nodes[move_root].terminal:
                break
            for _ in range(self.cfg.simulations):
                yield from self._simulate(tree, move_root)
            nxt = best_move(tree, move_root)
            if nxt is None:
                break
            move_root = nxt
            tree.moves.append(move_root)
            if self.on_move:
                self.on_move(tree, move_root)
        tau = self.cfg.critic_threshold
        tree.stats = {
            "seconds": time.perf_counter() - start,
            "env_steps": self.env_steps - steps0,
            "policy_calls": self.policy_calls - calls0,
            "nodes": len(tree.nodes),
            "won": float(any(tree.nodes[m].won for m in tree.moves)),
            # the self-critic's gate: an untrained critic can stop the tree from growing
            # (asked once per node, kept on the node: the counts are read off the tree)
            "critic_accepted": sum(n.critic is not None and n.critic > tau for n in tree.nodes),
            "critic_rejected": sum(n.critic is not None and n.critic <= tau for n in tree.nodes),
        }
        tree.snapshots.clear()  # engine state is only valid for this run
        self._memo = None
        return tree

    # -- one simulation ----------------------------------------------------------------------

    def _simulate(self, tree: Tree, move_root: int) -> Generator[Ask, Any, None]:
        path = [move_root]
        index = move_root
        while True:
            node = tree.nodes[index]
            if node.terminal:
                break
            if not node.expanded:
                if index == move_root or (yield from self._worth_expanding(tree, index)):
                    yield from self._expand(tree, index)
                if not node.children:
                    break  # rejected by the critic, or nothing to expand: evaluate here
            index = select_child(tree, index, self.cfg.c_puct, self.cfg.puct_form)
            fresh = not tree.nodes[index].visited
            yield from self._visit(tree, index)
            path.append(index)
            if fresh:
                break  # a leaf reached for the first time: evaluate it
        leaf = tree.nodes[index]
        # Every simulation under this move root stops at one absolute depth: its horizon.
        horizon = max(leaf.depth, tree.nodes[move_root].depth + self.cfg.max_depth)
        if leaf.terminal:
            value = outcome = leaf.progress
        else:
            value, outcome = yield from self._rollout(tree, index, horizon - leaf.depth)
        backup(tree, path, value, self.cfg.gamma, outcome, horizon)

    def _worth_expanding(self, tree: Tree, index: int) -> Generator[Ask, Any, bool]:
        """The self-critic gate: expand s only if critic(s) > tau (asked once per node)."""
        if not self.cfg.use_critic:
            return True
        node = tree.nodes[index]
        if node.critic is None:
            node.critic = yield from self._ask_critic(tree.state(index))
            self.policy_calls += 1
        return node.critic > self.cfg.critic_threshold

    # -- the questions, through the memo (search.memoise) ---------------------------------------

    def _ask(self, kind: str, state: State, candidates: Sequence[str] = ()
             ) -> Generator[Ask, Any, tuple[Any, bool]]:
        """The answer to one question, from the memo where it was asked before; also whether
        the model was asked."""
        found = self._memo.recall(kind, state, candidates) if self._memo is not None else None
        if found is not None:
            return found, False
        found = yield Ask(kind, state, tuple(candidates))  # type: ignore[arg-type]
        if self._memo is not None:
            self._memo.keep(kind, state, found, candidates)
        return found, True

    def _ask_prior(self, state: State, candidates: Sequence[str]) -> Generator[Ask, Any, list]:
        return (yield from self._ask("prior", state, candidates))[0]

    def _ask_act(self, state: State, candidates: Sequence[str]) -> Generator[Ask, Any, str]:
        """The greedy action: the argmax of the (remembered) prior under the memo, else the
        policy's own ``act``."""
        if self._memo is not None:
            return greedy((yield from self._ask_prior(state, candidates)), candidates)
        return (yield Ask("act", state, tuple(candidates)))

    def _ask_note(self, state: State) -> Generator[Ask, Any, str]:
        """A describing policy's note to go with an action taken in ``state``."""
        note, asked = yield from self._ask("describe", state)
        self.policy_calls += asked
        return str(note)

    def _ask_critic(self, state: State) -> Generator[Ask, Any, float]:
        return float((yield from self._ask("critic", state))[0])

    def _expand(self, tree: Tree, index: int) -> Generator[Ask, Any, None]:
        node = tree.nodes[index]
        node.expanded = True
        candidates = node.candidates
        if not candidates:
            node.terminal = True  # a dead end: nothing can be done here
            return
        probs = list((yield from self._ask_prior(tree.state(index), candidates)))
        self.policy_calls += 1
        chosen = self._choose(probs)
        tempered = [p ** (1.0 / self.cfg.prior_temperature) for p in probs]
        # Renormalised over the kept children (ours), or pi(a|s) itself: the mass of the
        # actions not expanded then stays out of PUCT's exploration term.
        kept = chosen if self.cfg.renormalise_prior else range(len(probs))
        total = sum(tempered[i] for i in kept) or 1.0
        for i in sorted(chosen, key=lambda i: -probs[i]):
            tree.add_child(index, candidates[i], tempered[i] / total)

    def _choose(self, probs: list[float]) -> list[int]:
        k = min(self.cfg.width, len(probs))
        order = sorted(range(len(probs)), key=lambda i: -probs[i])
        if self.cfg.expansion == "top_k":
            return order[:k]
        chosen: list[int] = []
        pool = list(range(len(probs)))
        for _ in range(k):  # weighted sampling without replacement
            weights = [max(probs[i], 1e-12) for i in pool]
            pick = self._rng.choices(pool, weights=weights)[0]
            chosen.append(pick)
            pool.remove(pick)
        return chosen

    def _visit(self, tree: Tree, index: int) -> Generator[Ask, Any, None]:
        """Traverse the edge into ``index``: step the engine the first time, restore after."""
        node = tree.nodes[index]
        if node.visited:
            return
        assert node.parent is not None and node.action is not None
        if self._describes:
            node.note = yield from self._ask_note(tree.state(node.parent))
        self._goto(tree, node.parent)
        step = self.env.step(node.action)
        self.env_steps += 1
        node.observation = step.observation
        node.frame = tree.keep_frame(step.image)
        node.terminal = step.done
        node.won = step.won
        node.progress = step.progress
        tree.snapshots[index] = self.env.snapshot()
        self._at = index
        if not step.done:
            node.candidates = yield from self._candidates(tree.state(index))

    def _goto(self, tree: Tree, index: int) -> None:
        if self._at != index:
            self.env.restore(tree.snapshots[index])
            self._at = index

    def _rollout(
        self, tree: Tree, index: int, budget: int
    ) -> Generator[Ask, Any, tuple[float, float]]:
        """Greedy simulation from ``index``: (gamma^k * r_o, r_o) of the state it ends in.

        The policy is greedy and the environment deterministic, so a second rollout from the
        same node with the same budget would repeat the first; it is reused, not re-run.
        """
        node = tree.nodes[index]
        for old in node.rollouts:
            if len(old.actions) == budget or (old.done and len(old.actions) <= budget):
                return self.cfg.gamma ** len(old.actions) * old.reward, old.reward
        self._goto(tree, index)
        state = tree.state(index)
        candidates = node.candidates
        actions: list[str] = []
        observations: list[str] = []
        offered: list[list[str]] = []
        notes: list[str | None] = []
        frames: list[str | None] = []
        reward, won, done = node.progress, False, False
        for _ in range(budget):
            action = yield from self._ask_act(state, candidates)
            self.policy_calls += 1
            offered.append(candidates)
            notes.append((yield from self._ask_note(state)) if self._describes else None)
            step = self.env.step(action)
            self.env_steps += 1
            actions.append(action)
            observations.append(step.observation)
            frames.append(tree.keep_frame(step.image))
            reward, won, done = step.progress, step.won, step.done
            if done:
                break
            state = state.child(action, step.observation, step.image, notes[-1])
            candidates = yield from self._candidates(state)
        self._at = None if actions else index
        written = notes if self._describes else None
        seen = frames if any(f is not None for f in frames) else None
        node.rollouts.append(Rollout(actions, observations, offered, reward, won, done, budget,
                                     written, seen))
        return self.cfg.gamma ** len(actions) * reward, reward

    def _candidates(self, state: State) -> Generator[Ask, Any, list[str]]:
        """The environment's actions in ``state`` (the engine is in it), plus the policy's own
        where the page takes free text (``search.candidates``)."""
        excluded = set(self.cfg.exclude_actions)
        if self.cfg.skip_idle and isinstance(self.env, IdleActions):
            excluded |= set(self.env.idle_actions())
        offered = [a for a in self.env.actions() if a not in excluded]
        form = free_text_form(self.env)
        if form is None or not self._writes:
            return offered
        replies, asked = yield from self._ask("propose", state)
        self.policy_calls += asked
        return with_proposals(offered, form, list(replies))
