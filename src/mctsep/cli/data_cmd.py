"""``mctsep data``: put the ALFWorld games and WebShop's files where the engines read them."""

from __future__ import annotations

from pathlib import Path

import typer
from rich.console import Console

app = typer.Typer(help="Prepare data sets.", no_args_is_help=True)


@app.command("unpack")
def unpack(
    source: Path = typer.Argument(..., help="Folder with the ALFWorld *.tar.xz archives."),
    dest: Path = typer.Argument(..., help="Writable folder; becomes ALFWORLD_DATA."),
) -> None:
    """Unpack the ALFWorld archives once (a second call is a no-op)."""
    from mctsep.envs.alfworld.unpack import unpack_alfworld

    done = unpack_alfworld(source, dest)
    msg = f"unpacked {', '.join(done)}" if done else "already unpacked"
    Console(stderr=True).print(f"{msg} -> {dest} (export ALFWORLD_DATA={dest})", highlight=False)


@app.command("unpack-webshop")
def unpack_webshop_cmd(
    source: Path = typer.Argument(..., help="Folder with WebShop's small set (../shared/webshop)."),
    dest: Path = typer.Argument(..., help="Writable folder; becomes WEBSHOP_DATA."),
) -> None:
    """Lay out WebShop's files as the official repository has them (a second call is a no-op)."""
    from mctsep.envs.webshop.unpack import unpack_webshop

    done = unpack_webshop(source, dest)
    msg = f"wrote {', '.join(done)}" if done else "already unpacked"
    Console(stderr=True).print(f"{msg} -> {dest} (export WEBSHOP_DATA={dest})", highlight=False)
