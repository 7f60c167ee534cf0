"""``mctsep branch``: a new run sharing another run's stages up to the first one a change reads."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

from mctsep.branch import branch as make_branch

console = Console(soft_wrap=True)  # paths stay whole when piped


def branch(
    source: Path = typer.Argument(..., help="A run folder (`mctsep run --out`) or its archive "
                                  "(`--archive`)."),
    out: Path = typer.Option(..., "--out", help="The new run folder."),
    sets: list[str] = typer.Option(
        [], "--set", metavar="KEY=VALUE", help="A setting of P's mining (search.pair_rule, "
        "search.pair_margin, search.pair_min_visits), of B's (search.b_rule), of SFT on B "
        "(train.b_epochs), of DPO (train.beta, train.rpo_alpha, train.dpo_learning_rate, "
        "...), what iteration 1 hands on (loop.carry), which B later SFT on B trains on "
        "(loop.b_scope) or how fast later iterations learn (loop.lr_decay), or more iterations "
        "(loop.iterations); repeatable."),
) -> None:
    """Branch a run: keep its stages up to iteration 1's DPO (or SFT on B), change P's or B's
    mining, SFT on B's or DPO's settings, and redo from there with `mctsep run --resume OUT`.

    A mining change derives iteration 1's B and P again from the source's trees (the search
    does not depend on it); phase 1, the trees, SFT on B and its evaluation, and the base
    model's evaluation are kept byte for byte, but for a change of B (search.b_rule,
    train.b_epochs), which redoes SFT on B and its evaluation. Settings phase 1 or the search
    reads are refused: `mctsep run --imitation-from SOURCE` is for those. loop.carry alone
    keeps all of iteration 1 and redoes iteration 2 onwards; loop.b_scope or loop.lr_decay
    alone also keeps iteration 2's search; a larger loop.iterations keeps everything and adds
    the iterations after the source's."""
    make_branch(source, out, sets, say=lambda m: console.print(m, highlight=False))
