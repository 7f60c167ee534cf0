"""Free-text pages (WebShop's search bar): the environment's offer plus the policy's proposals,
in the page's form, the same in search and evaluation; proposals asked once per state."""

from __future__ import annotations

from collections.abc import Sequence

from mctsep.config import SearchConfig
from mctsep.core.state import State
from mctsep.envs.base import Snapshot, Step, Task
from mctsep.evaluate.play import play
from mctsep.search.candidates import into_form, with_proposals
from mctsep.search.lockstep import search_lockstep
from mctsep.search.mcts import MCTS
from tests.search.fakes import FakePolicy

SHOP = Task("shop/1", "buy red shoes", "fashion", "shop", "shop")


class ShopEnv:
    """A search bar, then one results page: buying "red shoes" wins, anything else loses."""

    def __init__(self) -> None:
        self.query: str | None = None

    def reset(self, task: Task) -> str:
        self.query = None
        return "Instruction: buy red shoes [SEP] Search"

    def free_text(self) -> str | None:
        return "search[{}]" if self.query is None else None

    def actions(self) -> list[str]:
        return ["search[buy red shoes]"] if self.query is None else ["click[buy now]"]

    def step(self, action: str) -> Step:
        if self.query is None and action.startswith("search[") and action.endswith("]"):
            self.query = action[7:-1].lower()
            return Step(f"results for {self.query}", 0.0, False, False, 0.0)
        if self.query is not None and action == "click[buy now]":
            won = self.query == "red shoes"
            return Step("Thank you", float(won), True, won, float(won))
        return Step("Nothing happens.", 0.0, False, False, 0.0)

    def snapshot(self) -> Snapshot:
        return Snapshot(SHOP, (), self.query)

    def restore(self, snapshot: Snapshot) -> None:
        self.query = snapshot.payload

    def expert(self) -> list[str] | None:
        return ["search[red shoes]", "click[buy now]"]


class Writer(FakePolicy):
    """A fake policy that also writes: fixed proposals, counted."""

    def __init__(self, replies: Sequence[str], weights: dict[str, float]) -> None:
        super().__init__(weights, critic_value=0.9)
        self.replies = list(replies)
        self.proposed: list[State] = []

    def generate(self, state: State, max_new_tokens: int | None = None) -> str:
        return self.replies[0]

    def propose(self, state: State) -> list[str]:
        self.proposed.append(state)
        return list(self.replies)


def test_a_reply_is_put_into_the_pages_form() -> None:
    assert into_form("search[Red Shoes]", "search[{}]") == "search[Red Shoes]"
    assert into_form("  red shoes\nthen buy", "search[{}]") == "search[red shoes]"
    assert into_form("[red shoes]", "search[{}]") == "search[red shoes]"
    assert into_form("", "search[{}]") is None
    assert into_form("search[]", "search[{}]") is None
    # a reply cut off at the token limit keeps its text, not a second "search["
    assert into_form("Search[red shoes for m", "search[{}]") == "search[red shoes for m]"


def test_proposals_follow_the_offer_without_duplicates() -> None:
    offered = ["search[buy red shoes]"]
    found = with_proposals(offered, "search[{}]", ["red shoes", "SEARCH[buy red shoes]",
                                                   "search[red shoes]", ""])
    assert found == ["search[buy red shoes]", "search[red shoes]"]


def test_the_search_offers_the_policys_queries_and_asks_once_per_state() -> None:
    policy = Writer(["red shoes", "blue shoes"], {"search[red shoes]": 3.0})
    cfg = SearchConfig(simulations=3, max_depth=3, width=3, max_moves=3, seed=0)
    tree = MCTS(ShopEnv(), policy, cfg).search(SHOP)
    root = tree.nodes[0]
    assert root.candidates == ["search[buy red shoes]", "search[red shoes]",
                               "search[blue shoes]"]
    assert {tree.nodes[c].action for c in root.children} == set(root.candidates)
    assert tree.nodes[tree.moves[1]].action == "search[red shoes]"  # the only query that wins
    assert any(tree.nodes[m].won for m in tree.moves)
    assert len(policy.proposed) == 1  # the root's proposals, asked once (memo)
    # a results page takes no text: its candidates are the environment's own
    assert tree.nodes[tree.moves[1]].candidates == ["click[buy now]"]


def test_lockstep_asks_the_same_proposals_and_builds_the_same_tree() -> None:
    cfg = SearchConfig(simulations=3, max_depth=3, width=3, max_moves=3, seed=0)
    alone = MCTS(ShopEnv(), Writer(["red shoes", "blue shoes"], {}), cfg).search(SHOP)
    found = {}
    policy = Writer(["red shoes", "blue shoes"], {})
    search_lockstep([MCTS(ShopEnv(), policy, cfg)], [SHOP], policy,
                    lambda task, tree: found.setdefault(task.id, tree))
    assert found[SHOP.id].decisions() == alone.decisions()


def test_evaluation_chooses_among_the_same_candidates() -> None:
    policy = Writer(["red shoes"], {"search[red shoes]": 3.0})
    episode = play(ShopEnv(), policy, SHOP, max_steps=5)
    assert episode.actions == ["search[red shoes]", "click[buy now]"]
    assert episode.won
    # a policy that cannot write keeps to the environment's offer (and loses here)
    episode = play(ShopEnv(), FakePolicy(), SHOP, max_steps=5)
    assert episode.actions == ["search[buy red shoes]", "click[buy now]"] and not episode.won
