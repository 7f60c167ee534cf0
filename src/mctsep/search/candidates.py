"""What a state offers to choose from: the environment's actions, plus the policy's own text.

Most pages list every admissible action (ALFWorld's commands, WebShop's buttons). A page that
takes free text (WebShop's search bar, ``envs.base.FreeText``) admits infinitely many; there the
candidates are what the environment offers (WebShop: the instruction as the query) and the
policy's proposals (``GenerativePolicy.propose``: its greedy reply and seeded samples), each put
into the page's form. Search and evaluation build candidates with the same function, so a
policy is evaluated on the action set it was searched and trained on.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

from mctsep.envs.base import Env, FreeText


def free_text_form(env: Env) -> str | None:
    """The free-text action template of ``env``'s current page (``"search[{}]"``), or None."""
    return env.free_text() if isinstance(env, FreeText) else None


def into_form(reply: str, form: str) -> str | None:
    """A model's reply as an action of ``form``: kept when it already is one (``search[x]``),
    else its text put into the form; None when nothing is left."""
    head, _, tail = form.partition("{}")
    text = reply.strip().splitlines()[0].strip() if reply.strip() else ""
    if text.lower().startswith(head.lower()):  # already in the form (its end may be cut off)
        text = text[len(head):]
        if tail and text.endswith(tail):
            text = text[: len(text) - len(tail)]
    text = text.strip().strip("[]").strip()
    return form.format(text) if text else None


def with_proposals(offered: Sequence[str], form: str, replies: Iterable[str]) -> list[str]:
    """``offered`` followed by each reply in ``form``, duplicates (ignoring case) dropped."""
    out = list(offered)
    seen = {a.lower() for a in out}
    for reply in replies:
        action = into_form(reply, form)
        if action is not None and action.lower() not in seen:
            seen.add(action.lower())
            out.append(action)
    return out
