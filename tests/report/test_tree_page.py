"""The tree viewer: the played path and won nodes highlighted, big trees kept light, a visual
tree's frames shown as thumbnails of the run's own files."""

from __future__ import annotations

import re
import time
from pathlib import Path

from mctsep.report.tree_page import render_tree_page, tree_facts
from mctsep.search.mcts import MCTS
from mctsep.search.tree import ROOT, Tree
from tests.report.runs import MISLEADING, search_tree
from tests.search.fakes import TASK

NODE = re.compile(r"<details class=\"([^\"]*)\" id=\"n(\d+)\" data-depth=\"(\d+)\"( open)?>")


def nodes_of(html: str) -> dict[int, tuple[set[str], int, bool]]:
    return {int(i): (set(c.split()), int(d), bool(o)) for c, i, d, o in NODE.findall(html)}


def test_saved_page_highlights_the_moves_and_won_nodes(built_run: Path) -> None:
    tree = Tree.load(built_run / "iter_2/search/trees/fake__door.json")
    html = (built_run / "trees/iter_2__fake__door.html").read_text()
    found = nodes_of(html)
    assert len(found) == len(tree.nodes)
    assert len(tree.moves) > 1
    for i, node in enumerate(tree.nodes):
        classes = found[i][0]
        assert ("move" in classes) == (i in tree.moves)
        assert ("won" in classes) == node.won
        assert ("lost" in classes) == (node.terminal and not node.won)
    assert any(n.won for n in tree.nodes)
    # The played episode lists the moves in order, each linking to its node.
    episode = html.split("<h2>Played episode</h2>")[1].split("<h2>Tree</h2>")[0]
    links = [int(m) for m in re.findall(r"<li><a href=\"#n(\d+)\">", episode)]
    assert links == tree.moves[1:]
    assert "go b" in html and "lost" in html  # the misleading prior's pit was tried


def test_node_details_show_the_search_statistics() -> None:
    tree = search_tree(MISLEADING)
    html = render_tree_page(tree.to_json(), "t")
    node = next(n for n in tree.nodes if n.rollouts)
    rollout = node.rollouts[0]
    assert " &rarr; ".join(rollout.actions) in html
    assert f"r={rollout.reward:.2f}" in html
    assert f"Q {node.q:.2f}" in html and f"P {node.prior:.2f}" in html
    if node.critic is not None:
        assert f"critic {node.critic:.2f}" in html
    assert tree.nodes[ROOT].observation in html
    asked = sum(n.critic is not None for n in tree.nodes)
    facts = tree_facts(tree.to_json())
    assert facts["critic_accepted"] + facts["critic_rejected"] == asked
    assert f"accepted {facts['critic_accepted']}, rejected {facts['critic_rejected']}" in html


def test_only_the_top_two_levels_start_open() -> None:
    html = render_tree_page(search_tree(MISLEADING).to_json(), "t")
    for _classes, depth, opened in nodes_of(html).values():
        assert opened == (depth < 2)


def test_a_crafted_tree_file_neither_runs_script_nor_crashes_the_page() -> None:
    """Tree files are user input: every value is escaped, ill-typed numbers are ignored."""
    data = search_tree(MISLEADING).to_json()
    script = "<script>alert(1)</script>"
    for node in data["nodes"]:
        node["visits"] = script
    data["nodes"][1]["depth"] = "deep"
    data["nodes"][1]["children"] = ["x", 10**9, *data["nodes"][1]["children"]]
    data["nodes"][2]["rollouts"] = "not a list"
    data["moves"] = [*data["moves"], "y"]
    data["stats"] = {"seconds": script}
    data["task"] = {**data["task"], "task_type": script}
    html = render_tree_page(data, script)
    assert "<script>alert" not in html and "&lt;script&gt;" in html
    facts = tree_facts(data)
    assert facts["seconds"] is None and facts["type"] == script  # escaped where it is shown
    assert facts["max_depth"] == max(n["depth"] for n in data["nodes"][2:])


def big_tree(n: int = 3000, candidates: int = 40) -> Tree:
    """A bushy tree of ``n`` nodes, every state with ``candidates`` admissible actions."""
    cands = [f"take object {k} from receptacle {k % 7}" for k in range(candidates)]
    tree = Tree.new(TASK, "You are in the middle of a room. " * 5, cands)
    frontier = [ROOT]
    while len(tree.nodes) < n:
        parent = frontier.pop(0)
        for k in range(3):
            child = tree.add_child(parent, cands[k], 1 / 3)
            node = tree.nodes[child]
            node.observation, node.candidates = "You see a thing.", cands
            node.visits, node.q = 1, 0.5
            frontier.append(child)
    path = [ROOT]
    while tree.nodes[path[-1]].children:
        path.append(tree.nodes[path[-1]].children[0])
    tree.moves = path
    tree.nodes[path[-1]].won = tree.nodes[path[-1]].terminal = True
    return tree


def test_a_few_thousand_nodes_stay_light() -> None:
    tree = big_tree()
    start = time.perf_counter()
    html = render_tree_page(tree.to_json(), "big")
    assert time.perf_counter() - start < 5
    assert len(html) < 2_500_000, len(html)
    assert len(nodes_of(html)) == len(tree.nodes)
    # Candidate lists only at the move roots; elsewhere just their count.
    assert html.count("<li>take object 39 from receptacle 4</li>") == len(tree.moves)
    assert tree_facts(tree.to_json())["won"] is True


def test_a_visual_trees_page_shows_each_nodes_frame_and_note(tmp_path: Path) -> None:
    """Thumbnails link the run's own PNG files (relative to the page); notes are printed."""
    from mctsep.collect.writer import frames_dir
    from mctsep.report.build import write_tree_pages
    from mctsep.report.data import load_run
    from tests.report.runs import full_run
    from tests.search.test_notes import CFG, DescribingPolicy, VisualFakeEnv

    root = full_run(tmp_path / "run")
    search = root / "iter_1" / "search"
    tree = MCTS(VisualFakeEnv(max_steps=6), DescribingPolicy(), CFG).search(TASK)
    tree.save(search / "trees" / "visual.json", frames_dir(search))
    rows = write_tree_pages(load_run(root))
    assert {r["task"] for r in rows} >= {"visual", "fake__door"}
    page = root / "trees" / "iter_1__visual.html"
    html = page.read_text()
    sources = re.findall(r"<img class=\"frame\" src=\"([^\"]+)\"", html)
    visited = [n for n in tree.nodes if n.visited]
    assert len(sources) >= len(visited)  # every visited node, and the played moves again
    assert {s.rsplit("/", 1)[1][:-4] for s in sources} == {n.frame for n in visited}
    assert all((page.parent / s).resolve().is_file() for s in sources)  # the run's own files
    assert all(s.startswith("../iter_1/search/frames/") for s in sources)
    noted = [n for n in tree.nodes if n.note]
    assert noted and all(n.note in html for n in noted)
    text = (root / "trees" / "iter_1__fake__door.html").read_text()
    assert "<img class=\"frame\"" not in text and "what_you_see" not in text


def test_a_crafted_frame_name_is_not_put_in_the_page() -> None:
    data = search_tree(MISLEADING).to_json()
    data["nodes"][0]["frame"] = "\"><script>alert(1)</script>"
    html = render_tree_page(data, "t", frames="../frames")
    assert "<script>alert" not in html and "<img class=\"frame\"" not in html
