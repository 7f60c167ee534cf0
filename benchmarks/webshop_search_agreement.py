"""Agreement of mctsep's WebShop search engine with WebShop's own (pyserini's LuceneSearcher).

    WEBSHOP_DATA=... python benchmarks/webshop_search_agreement.py [--queries 500]
        [--pyserini-python PYTHON] [--index DIR | --index-tar FILE] [--human-goals FILE]

The queries, in a fixed order: each product's synthetic goal ``instruction`` in
``data/items_ins_v2_1000.json`` (file order, where present), then the human goal strings of
``human_goals.json`` until there are ``--queries``. Each runs through both engines with k=50
(WebShop's ``SEARCH_RETURN_N``); the table gives how often the top hit is the same, how often the
first page (top 10) holds the same products, the mean overlap of the first pages, how often the
whole ranked list of 50 is identical, and the largest score difference on the hits both return
(pyserini reports scores rounded to 1e-4).

pyserini is not a dependency of mctsep (it needs Java and torch). Give ``--pyserini-python`` a
Python that has it, and the searches run there in a child process (the rest here, in the
project's environment); without it, pyserini is imported in this process. A throwaway
environment that works::

    python3.11 -m venv /tmp/pyserini-venv
    /tmp/pyserini-venv/bin/pip install torch==2.13.0            # the CPU wheel
    /tmp/pyserini-venv/bin/pip install --no-deps pyserini==0.22.0  # Anserini 0.22 = Lucene 9.5
    /tmp/pyserini-venv/bin/pip install pyjnius numpy "transformers<4.40" faiss-cpu onnxruntime \\
        pandas tqdm pyyaml scipy scikit-learn
    JAVA_HOME=/usr/lib/jvm/java-17-openjdk-amd64 python benchmarks/webshop_search_agreement.py \\
        --pyserini-python /tmp/pyserini-venv/bin/python

The index is the shipped Lucene 9.5 one (``../shared/webshop/search_engine/indexes_1k.tar.gz``,
unpacked into a temporary folder) unless ``--index`` names one; pyserini 0.21 and older (Lucene
9.4 / 8) cannot read it.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from mctsep.cli.tables import print_table
from mctsep.envs.webshop.layout import DOCUMENTS, INSTRUCTIONS, data_root
from mctsep.envs.webshop.search import SEARCH_RETURN_N, SearchEngine

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "webshop"
PAGE = 10


def goal_queries(root: Path, human_goals: Path, n: int) -> list[str]:
    """Synthetic instructions in file order, then human goals, ``n`` in all (fixed order)."""
    instructions = json.loads((root / INSTRUCTIONS).read_text(encoding="utf-8"))
    queries = [v["instruction"] for v in instructions.values() if v.get("instruction")][:n]
    if len(queries) < n:
        humans = json.loads(human_goals.read_text(encoding="utf-8"))
        queries += [str(g) for g in humans[: n - len(queries)]]
    if len(queries) < n:
        raise SystemExit(f"only {len(queries)} goal strings found, {n} asked for")
    return queries


def find_index(args: argparse.Namespace, scratch: Path) -> Path:
    if args.index is not None:
        return args.index
    if not args.index_tar.is_file():
        raise SystemExit(f"no index: {args.index_tar} is missing; give --index DIR")
    with tarfile.open(args.index_tar) as tar:
        tar.extractall(scratch, filter="data")
    found = [p.parent for p in scratch.rglob("segments_*")]
    if len(found) != 1:
        raise SystemExit(f"{args.index_tar} holds {len(found)} Lucene indexes, not one")
    return found[0]


# Runs where pyserini is (this process or a child): queries as JSON on stdin, hits on stdout.
LUCENE_SEARCH = """
import json, sys, time
index, k = sys.argv[1], int(sys.argv[2])
try:
    from pyserini.search.lucene import LuceneSearcher
except ImportError as err:
    sys.exit(f"pyserini could not be imported ({err}); it is no dependency of mctsep: see "
             "benchmarks/webshop_search_agreement.py's docstring for an environment that has it "
             "(pyserini 0.22.0, a JDK 11+ with JAVA_HOME set)")
searcher = LuceneSearcher(index)
queries = json.load(sys.stdin)
start = time.perf_counter()
hits = [[(h.docid, h.score) for h in searcher.search(q, k=k)] for q in queries]
json.dump({"hits": hits, "seconds": time.perf_counter() - start}, sys.stdout)
"""


def lucene_hits(
    index: Path, queries: list[str], k: int, python: str | None
) -> tuple[list[list[tuple[str, float]]], float]:
    """pyserini's hits (docid, score) for each query, and the seconds the searches took."""
    command = [python or sys.executable, "-c", LUCENE_SEARCH, str(index), str(k)]
    done = subprocess.run(command, input=json.dumps(queries), capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"pyserini's searches failed:\n{done.stderr.strip()[-2000:]}")
    out = json.loads(done.stdout)
    return [[(d, float(s)) for d, s in hits] for hits in out["hits"]], out["seconds"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=None, help="WebShop folder ($WEBSHOP_DATA)")
    parser.add_argument("--queries", type=int, default=500)
    parser.add_argument("--k", type=int, default=SEARCH_RETURN_N)
    parser.add_argument("--index", type=Path, default=None, help="a pyserini Lucene index")
    parser.add_argument(
        "--index-tar", type=Path, default=SHARED / "search_engine" / "indexes_1k.tar.gz"
    )
    parser.add_argument("--human-goals", type=Path, default=SHARED / "human_goals.json")
    parser.add_argument("--show", type=int, default=5, help="disagreeing queries to print")
    parser.add_argument(
        "--pyserini-python", default=None, help="a Python with pyserini (default: this one)"
    )
    args = parser.parse_args()

    root = data_root(args.data)
    queries = goal_queries(root, args.human_goals, args.queries)
    console = Console()

    start = time.perf_counter()
    ours = SearchEngine.from_documents(root / DOCUMENTS)
    build_s = time.perf_counter() - start
    start = time.perf_counter()
    mine = [ours.search_scores(q, args.k) for q in queries]
    ours_s = time.perf_counter() - start

    with tempfile.TemporaryDirectory() as scratch:
        index = find_index(args, Path(scratch))
        theirs, lucene_s = lucene_hits(index, queries, args.k, args.pyserini_python)

    top1 = page_same = full_same = 0
    overlaps: list[float] = []
    score_diff = 0.0
    disagreeing: list[int] = []
    for i, (a, b) in enumerate(zip(mine, theirs, strict=True)):
        ids_a = [asin for asin, _ in a]
        ids_b = [asin for asin, _ in b]
        top1 += ids_a[:1] == ids_b[:1]
        page_a, page_b = set(ids_a[:PAGE]), set(ids_b[:PAGE])
        page_same += page_a == page_b
        overlaps.append(len(page_a & page_b) / max(len(page_a), len(page_b), 1))
        full_same += ids_a == ids_b
        if ids_a != ids_b:
            disagreeing.append(i)
        scores_b = dict(b)
        for asin, score in a:
            if asin in scores_b:
                score_diff = max(score_diff, abs(score - scores_b[asin]))

    n = len(queries)
    table = Table(title=f"WebShop search: mctsep vs pyserini, {n} goal queries, k={args.k}")
    table.add_column("measure")
    table.add_column("value", justify="right")
    table.add_row("top-1 the same", f"{top1}/{n} ({top1 / n:.1%})")
    table.add_row("top-10 set the same", f"{page_same}/{n} ({page_same / n:.1%})")
    table.add_row("mean overlap@10", f"{sum(overlaps) / n:.4f}")
    table.add_row(f"all {args.k} in the same order", f"{full_same}/{n} ({full_same / n:.1%})")
    table.add_row("max |score difference|", f"{score_diff:.2e}")
    table.add_row("mctsep index build", f"{build_s:.2f} s")
    table.add_row("mctsep queries", f"{n / ours_s:.0f} /s")
    table.add_row("pyserini queries", f"{n / lucene_s:.0f} /s")
    print_table(console, table, machine=True)
    for i in disagreeing[: args.show]:
        console.print(f"[bold]{queries[i]!r}[/bold]", highlight=False)
        console.print(f"  mctsep:   {mine[i][:PAGE]}", highlight=False)
        console.print(f"  pyserini: {theirs[i][:PAGE]}", highlight=False)


if __name__ == "__main__":
    os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")
    main()
