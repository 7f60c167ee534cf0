"""One HTML page per saved search tree: the played episode, then the tree as nested <details>.

Works from the JSON that ``Tree.to_json`` writes (not from ``Tree``), so it reads trees of any
age without the environment. Trees reach a few thousand nodes, so the page stays light: nodes
below depth 2 start collapsed (a browser does not lay out closed <details>), rollouts print
their actions and reward but not their observations, and candidate lists are printed only for
the move roots, where they explain the choice that was made.

Highlighting: the move roots (``tree["moves"]``, the path the episode actually took) are yellow,
won nodes green, terminal failures red; nodes with a win somewhere below them carry a small
marker so a collapsed branch that holds a success is visible.

A visual environment's tree names each node's frame (``"frame"``: its sha; the PNG files lie
in the folder the tree records, ``search.tree``): given where that folder is from the page
(``frames``), every visited node shows its frame as a thumbnail beside its observation, and
the played episode one per move. Images load lazily, so a big tree costs what is opened. A
describing policy's note on a node (``"note"``, the what_you_see written with its action about
the state before) is printed with it.
"""

from __future__ import annotations

import re
from typing import Any

from mctsep.report.html import esc, page

OPEN_DEPTH = 2  # nodes shallower than this start open
OBS_CHARS = 1500  # longer observations are cut (ALFWorld's first observation is the longest)
THUMB = 112  # pixels of a frame's thumbnail (a BabyAI view is 224 x 224)
_SHA = re.compile(r"^[0-9a-f]{8,64}$")  # a frame name: anything else in a tree file is ignored


def _int(value: Any, default: int | None = 0) -> int | None:
    """An integer field of a tree file, or ``default`` where it holds anything else."""
    return value if isinstance(value, int) and not isinstance(value, bool) else default


def _nodes(data: dict[str, Any]) -> list[dict[str, Any]]:
    """The nodes with their integer fields checked: a tree file is user input (a crafted or
    damaged one must neither crash the report half-way nor run script in the page)."""
    raw = data.get("nodes")
    out = []
    for node in raw if isinstance(raw, list) else []:
        node = dict(node) if isinstance(node, dict) else {}
        node["depth"] = _int(node.get("depth"))
        node["visits"] = _int(node.get("visits"))
        node["parent"] = _int(node.get("parent"), None)
        kids = node.get("children")
        node["children"] = [c for c in kids if _int(c, None) is not None] \
            if isinstance(kids, list) else []
        for key in ("rollouts", "candidates"):
            items = node.get(key)
            node[key] = items if isinstance(items, list) else []
        node["rollouts"] = [r for r in node["rollouts"] if isinstance(r, dict)]
        out.append(node)
    return out


def _moves(data: dict[str, Any], nodes: list[dict[str, Any]]) -> list[int]:
    raw = data.get("moves", [0])
    return [m for m in raw if _int(m, None) is not None and 0 <= m < len(nodes)] \
        if isinstance(raw, list) else []


def tree_facts(data: dict[str, Any]) -> dict[str, Any]:
    """The numbers the report's tree index shows for one tree."""
    nodes = _nodes(data)
    moves = _moves(data, nodes)
    stats = data.get("stats") if isinstance(data.get("stats"), dict) else {}
    task = data.get("task") if isinstance(data.get("task"), dict) else {}
    return {
        "type": str(task.get("task_type", "?")),
        "nodes": len(nodes),
        "moves": max(0, len(moves) - 1),
        "won": bool(stats.get("won")) or any(nodes[m].get("won") for m in moves),
        "won_nodes": sum(1 for n in nodes if n.get("won")),
        "max_depth": max((n.get("depth", 0) for n in nodes), default=0),
        "seconds": seconds if isinstance(seconds := stats.get("seconds"), int | float) else None,
        "env_steps": stats.get("env_steps"),
        "policy_calls": stats.get("policy_calls"),
        # the self-critic's gate: how often it let a node expand (None: trees before 2026-12-17)
        "critic_accepted": _int(stats.get("critic_accepted"), None),
        "critic_rejected": _int(stats.get("critic_rejected"), None),
    }


def render_tree_page(
    data: dict[str, Any], title: str, back: str = "../report.html", all_candidates: bool = False,
    frames: str | None = None,
) -> str:
    """The page for one tree. ``back`` links to the report; ``all_candidates`` prints the
    admissible actions of every node, not just of the move roots (heavier pages); ``frames``
    is the URL of the tree's frames folder from the page (None: no thumbnails)."""
    nodes = _nodes(data)
    thumb = _thumbnails(frames)
    moves = _moves(data, nodes)
    task = data.get("task") if isinstance(data.get("task"), dict) else {}
    facts = tree_facts(data)
    won_below = _wins_below(nodes)
    parts = [
        f"<p class=\"sub\"><a href=\"{esc(back)}\">&larr; report</a></p>",
        f"<h1>Search tree: {esc(title)}</h1>",
        "<dl class=\"kv\">",
        _kv("task", task.get("id", "?")),
        _kv("type", task.get("task_type", "?")),
        _kv("goal", data.get("goal", "")),
        _kv("episode", ("<span class=\"yes\">won</span>" if facts["won"]
                        else "<span class=\"no\">not won</span>")
            + f" after {facts['moves']} moves", raw=True),
        _kv("tree", f"{facts['nodes']} nodes, depth {facts['max_depth']}, "
                    f"{facts['won_nodes']} won nodes"),
        _kv("critic", "-" if facts["critic_accepted"] is None else
            f"accepted {facts['critic_accepted']}, rejected {facts['critic_rejected']}"),
        _kv("cost", ", ".join(f"{k.replace('_', ' ')} {_num(facts[k])}"
                              for k in ("seconds", "env_steps", "policy_calls")
                              if facts[k] is not None) or "-"),
        "</dl>",
        "<h2>Played episode</h2>",
        _episode(nodes, moves, thumb),
        "<h2>Tree</h2>",
        "<div class=\"toolbar\">"
        "<button data-do=\"path\">open played path</button>"
        "<button data-do=\"won\">open won nodes</button>"
        "<button data-do=\"collapse\">collapse to depth 2</button>"
        "<button data-do=\"all\">open everything</button>"
        "<span class=\"legend\">"
        "<span><i class=\"sw\" style=\"background:var(--move-bg)\"></i>played move</span>"
        "<span><i class=\"sw\" style=\"background:var(--good-bg)\"></i>won</span>"
        "<span><span class=\"tag won\">win below</span></span>"
        "<span><span class=\"tag lost\">lost</span> terminal, not won</span>"
        "</span></div>",
        "<p class=\"sub\">N visits, Q mean return of the edge, P prior, critic the self-critic's "
        "score (when asked).</p>",
    ]
    if nodes:
        parts.append(_subtree(nodes, 0, set(moves), won_below, all_candidates, thumb))
    else:
        parts.append("<p class=\"note\">This tree has no nodes.</p>")
    return page(f"tree {title}", "\n".join(parts))


def _thumbnails(frames: str | None) -> Any:
    """``node -> <img> html`` for the nodes that name a frame ("" for the others)."""

    def thumb(node: dict[str, Any]) -> str:
        sha = node.get("frame")
        if frames is None or not isinstance(sha, str) or not _SHA.match(sha):
            return ""
        src = f"{frames.rstrip('/')}/{sha}.png"
        return (f"<img class=\"frame\" src=\"{esc(src)}\" width=\"{THUMB}\" "
                f"height=\"{THUMB}\" loading=\"lazy\" alt=\"frame {esc(sha[:8])}\">")

    return thumb


def _note(node: dict[str, Any]) -> str:
    note = node.get("note")
    if not isinstance(note, str):
        return ""
    return f"<div class=\"seen\"><span class=\"m\">what_you_see</span> {esc(_cut(note, 600))}</div>"


def _kv(key: str, value: object, raw: bool = False) -> str:
    return f"<dt>{esc(key)}</dt><dd>{value if raw else esc(value)}</dd>"


def _num(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.1f}" if not value.is_integer() else str(int(value))
    return str(value)


def _wins_below(nodes: list[dict[str, Any]]) -> set[int]:
    """Indices with a won node strictly below them."""
    out: set[int] = set()
    for node in nodes:
        if not node.get("won"):
            continue
        parent = node.get("parent")
        while parent is not None and parent not in out and 0 <= parent < len(nodes):
            out.add(parent)
            parent = nodes[parent].get("parent")
    return out


def _episode(nodes: list[dict[str, Any]], moves: list[int], thumb: Any) -> str:
    if len(moves) <= 1:
        first = nodes[0].get("observation") if nodes else None
        return ("<p class=\"note\">No move was played.</p>"
                + (f"<div class=\"body\"><div class=\"obs\">{esc(_cut(first))}</div></div>"
                   if first else ""))
    items = []
    root_obs = nodes[moves[0]].get("observation") or ""
    items.append(f"<p class=\"sub\">{thumb(nodes[moves[0]])}<a href=\"#n{moves[0]}\">start</a>: "
                 f"{esc(_cut(root_obs, 300))}</p><ol class=\"moves\">")
    for m in moves[1:]:
        n = nodes[m]
        flag = (" <span class=\"tag won\">won</span>" if n.get("won")
                else " <span class=\"tag lost\">lost</span>" if n.get("terminal") else "")
        items.append(
            f"<li>{thumb(n)}<a href=\"#n{m}\"><span class=\"act\">{esc(n.get('action'))}</span>"
            f"</a><span class=\"m\">N {esc(n['visits'])} &middot; Q {_f(n.get('q'))}</span>{flag}"
            f"{_note(n)}"
            f"<br><span class=\"obs\">{esc(_cut(n.get('observation') or '', 300))}</span></li>"
        )
    items.append("</ol>")
    return "".join(items)


def _subtree(
    nodes: list[dict[str, Any]], index: int, moves: set[int], won_below: set[int],
    all_candidates: bool, thumb: Any,
) -> str:
    """Nested <details> for ``index`` and everything below it (iterative: no recursion limit)."""
    out: list[str] = []
    stack: list[tuple[int, bool]] = [(index, False)]  # (node, closing?)
    while stack:
        i, closing = stack.pop()
        if closing:
            out.append("</div></details>")
            continue
        node = nodes[i]
        out.append(_open_node(i, node, i in moves, i in won_below, all_candidates, thumb))
        stack.append((i, True))
        children = [c for c in node.get("children", []) if 0 <= c < len(nodes)]
        stack.extend((c, False) for c in reversed(children))
    return "".join(out)


def _open_node(
    i: int, node: dict[str, Any], on_path: bool, win_below: bool, all_candidates: bool,
    thumb: Any,
) -> str:
    depth = node["depth"]
    visited = node.get("observation") is not None
    won, terminal = bool(node.get("won")), bool(node.get("terminal"))
    # One list of (holds, css class, tag) drives both the node's classes and its tags.
    flags = [(on_path, "move", "played"), (won, "won", "won"),
             (terminal and not won, "lost", "lost"), (not visited, "unvisited", "unvisited")]
    classes = ["node", *(["root"] if i == 0 else []), *(c for f, c, _ in flags if f)]
    label = "(start)" if node.get("action") is None else node["action"]
    metrics = [f"N {node['visits']}", f"Q {_f(node.get('q'))}",
               f"P {_f(node.get('prior'))}"]
    if node.get("critic") is not None:
        metrics.append(f"critic {_f(node.get('critic'))}")
    if node.get("progress"):
        metrics.append(f"progress {_f(node.get('progress'))}")
    rollouts = node.get("rollouts") or []
    tag_class = {"unvisited": "muted"}
    tags = [f"<span class=\"tag {tag_class.get(c, c)}\">{t}</span>" for f, c, t in flags if f]
    if win_below:
        tags.append("<span class=\"tag won\">win below</span>")
    if rollouts:
        tags.append(f"<span class=\"tag muted\">{len(rollouts)} rollout"
                    f"{'s' if len(rollouts) != 1 else ''}</span>")
    summary = (f"<summary><span class=\"idx\">#{i}</span><span class=\"act\">{esc(label)}</span>"
               + "".join(f"<span class=\"m\">{esc(m)}</span>" for m in metrics)
               + "".join(tags) + "</summary>")
    body = ["<div class=\"body\">", _note(node)]
    if visited:
        body.append(f"{thumb(node)}<div class=\"obs\">{esc(_cut(node['observation']))}</div>")
    if rollouts:
        body.append(_rollouts(rollouts))
    candidates = node.get("candidates") or []
    if candidates and (on_path or all_candidates):
        body.append(f"<details><summary>{len(candidates)} admissible actions</summary><ul>"
                    + "".join(f"<li>{esc(c)}</li>" for c in candidates) + "</ul></details>")
    elif candidates:
        body.append(f"<div class=\"m\" style=\"margin:0\">{len(candidates)} admissible actions"
                    "</div>")
    opened = " open" if depth < OPEN_DEPTH else ""
    return (f"<details class=\"{' '.join(classes)}\" id=\"n{i}\" data-depth=\"{depth}\"{opened}>"
            + summary + "".join(body) + "</div><div class=\"kids\">")


def _rollouts(rollouts: list[dict[str, Any]]) -> str:
    items = []
    for r in rollouts:
        status = "won" if r.get("won") else "done" if r.get("done") else "horizon"
        actions = " &rarr; ".join(esc(a) for a in r.get("actions", [])) or "(no action)"
        obs = r.get("observations") or []
        last = f"<br><span class=\"m\" style=\"margin:0\">{esc(_cut(obs[-1], 160))}</span>" \
            if obs else ""
        items.append(f"<li><span class=\"r\">r={_f(r.get('reward'))}</span>"
                     f"<span class=\"tag {'won' if r.get('won') else 'muted'}\">{status}</span> "
                     f"{actions}{last}</li>")
    return (f"<details class=\"ro\"><summary>rollouts ({len(rollouts)})</summary><ol>"
            + "".join(items) + "</ol></details>")


def _f(value: Any) -> str:
    return f"{value:.2f}" if isinstance(value, int | float) else "-"


def _cut(text: str | None, limit: int = OBS_CHARS) -> str:
    text = text or ""
    return text if len(text) <= limit else text[: limit - 1] + "\u2026"
