"""A run folder packed small enough to commit, and unpacked again to continue it elsewhere.

Why: a session on this project's machines stops after three hours and the next may start on a
fresh machine, so a run that takes longer lives in the repository (``results/<date>-<name>/``).
A run folder holds megabytes of trees, episodes and rows (JSON, which gzip shrinks ~10x) and
LoRA adapters in float32; the archive gzips every ``.json``/``.jsonl`` file and stores adapter
weights in 16 bits. ``pack`` is incremental (a file whose size and mtime are unchanged since the
last pack is not rewritten), so the pipeline packs after every stage at no cost; ``unpack``
restores the run folder, adapters in the dtype they were trained in, so ``mctsep run --resume``
continues it exactly where the archive stopped.

Adapter precision: packing a float32 adapter to 16 bits rounds it, so a stage re-evaluated from
the archive could differ in a close decision from the run's own evaluation. A run meant to be
archived sets ``train.adapter_dtype`` (float16 in configs/webshop_cpu.yaml and
configs/alfworld_reference.yaml): its adapters are rounded when trained, before anything uses
them, and the archive then stores them bit for bit. The manifest says which files were rounded.

Not archived: hidden files (locks, a stage's ``.pending`` or ``.tmp`` folder: a half-finished
stage is redone on resume) and ``report/`` (``mctsep report`` draws it again from the files).

A branch (``mctsep branch``) shares most of its files with its source run: packed with
``base=`` the source's archive, a file whose size, mtime and content equal the base's is not
stored again; its manifest entry names the archive that holds it (``"archive"``, a path relative
to this one, so the two move together in a clone). A branch of 11 MB of new stages then commits
11 MB, not the source's 41 MB again.

A DPO adapter that stacks its incoming adapter (``train.reference: start`` concatenates the two)
is stored as the rank rows it adds, named ``adapter_model.tail.safetensors``; its entry names
the adapter it stacks (``"stacked_on"``) and unpacking joins them back byte for byte
(``mctsep.stacked_adapters``): half the bytes, never an approximation.
"""

from __future__ import annotations

import gzip
import hashlib
import os
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mctsep import stacked_adapters
from mctsep.core.atomic import atomic_open, write_json
from mctsep.core.cache_dir import cache_dir
from mctsep.core.errors import UserError
from mctsep.core.files import read_json

MANIFEST = "ARCHIVE.json"
FORMAT = 1
FORMAT_WITH_BASE = 2  # some entries are stored by another archive ("archive" in the entry)
READABLE = (FORMAT, FORMAT_WITH_BASE)
ADAPTER_FILE = "adapter_model.safetensors"
CONFIG_FILE = "adapter_config.json"
TAIL_FILE = "adapter_model.tail.safetensors"  # a stacked adapter's own rank rows
# the report (`mctsep report` draws it again from the files): report.html, plots/, trees/ at the
# run's top level (a search's trees lie deeper, in iter_<i>/search/trees/, and are archived)
REPORT = ("report.html", "plots", "trees")
# In a run folder (hidden, so never archived): the archive it was last packed into or unpacked
# from, so `mctsep run --resume RUN` in place keeps packing there (``remembered``).
POINTER = ".archive"
GZIPPED = (".json", ".jsonl")
SIXTEEN_BITS = ("float16", "bfloat16")
FLOAT_CODES = {"F64": "float64", "F32": "float32", "F16": "float16", "BF16": "bfloat16"}


class ArchiveError(UserError):
    """A folder that is not an archive, or an archive that cannot be unpacked where asked."""


@dataclass(frozen=True)
class PackResult:
    written: int  # files (re)written this time
    unchanged: int  # files the last pack already holds
    removed: int  # stored files whose source is gone
    bytes: int  # the archive's size after packing (its own files)
    shared: int = 0  # files the base archive holds, referenced and not stored again


def is_archive(folder: Path) -> bool:
    return (Path(folder) / MANIFEST).is_file()


def _sources(run: Path) -> list[Path]:
    """Every file of ``run`` to archive, in a fixed order."""
    found = []
    for path in sorted(run.rglob("*")):
        rel = path.relative_to(run)
        if not path.is_file() or any(p.startswith(".") for p in rel.parts):
            continue
        if rel.parts[0] in REPORT:
            continue
        found.append(path)
    return found


def _stored_name(rel: str) -> str:
    return f"{rel}.gz" if rel.endswith(GZIPPED) else rel


def _holder(archive: Path, entry: dict[str, Any]) -> Path:
    """The archive that stores a manifest entry's file: ``archive``, or the base it names."""
    return Path(archive) / entry["archive"] if "archive" in entry else Path(archive)


def stored_path(archive: Path, entry: dict[str, Any]) -> Path:
    """Where a manifest entry's file lies."""
    return _holder(archive, entry) / entry["stored"]


def _read_manifest(archive: Path) -> dict[str, Any]:
    manifest = read_json(Path(archive) / MANIFEST, dict)
    if manifest.get("format") not in READABLE:
        raise ArchiveError(f"{Path(archive) / MANIFEST}: archive format "
                           f"{manifest.get('format')!r}, this mctsep reads formats "
                           f"{', '.join(map(str, READABLE))}: unpack it with the mctsep that "
                           "wrote it")
    return manifest


def _same_as_stored(src: Path, rel: str, archive: Path, entry: dict[str, Any]) -> bool:
    """``src`` holds what ``archive``'s entry for ``rel`` restores to. A rounded adapter cannot
    be compared (the archive holds it in 16 bits); its size and mtime decide."""
    if "rounded_to" in entry:
        return True
    if "stacked_on" in entry:
        return adapter_bytes(archive, entry) == src.read_bytes()
    stored = stored_path(archive, entry)
    if entry["stored"] != rel:
        with gzip.open(stored, "rb") as fh:
            return fh.read() == src.read_bytes()
    return stored.read_bytes() == src.read_bytes()


def _tmp(path: Path) -> Path:
    return path.with_name(f".{path.name}.tmp")


def _gzip(src: Path, dst: Path) -> None:
    tmp = _tmp(dst)
    # mtime=0: the same file packs to the same bytes, so git sees no change where none is
    with src.open("rb") as fin, open(tmp, "wb") as raw, \
            gzip.GzipFile(fileobj=raw, mode="wb", mtime=0, filename="") as fout:
        shutil.copyfileobj(fin, fout)
    tmp.replace(dst)


def _gunzip(src: Path, dst: Path) -> None:
    tmp = _tmp(dst)
    with gzip.open(src, "rb") as fin, open(tmp, "wb") as fout:
        shutil.copyfileobj(fin, fout)
    tmp.replace(dst)


def _copy(src: Path, dst: Path) -> None:
    tmp = _tmp(dst)
    shutil.copyfile(src, tmp)
    tmp.replace(dst)


def tensor_dtypes(path: Path) -> set[str]:
    """The dtypes of a safetensors file's floating tensors ('float32', ...)."""
    from safetensors import safe_open

    with safe_open(str(path), framework="pt") as fh:
        codes = {fh.get_slice(k).get_dtype() for k in fh.keys()}  # noqa: SIM118
    return {FLOAT_CODES[c] for c in codes if c in FLOAT_CODES}


def cast_safetensors(src: Path, dst: Path, dtype: str) -> None:
    """``src``'s tensors with every floating one cast to ``dtype``, written to ``dst``
    atomically (``src`` may be ``dst``)."""
    import torch
    from safetensors.torch import load_file, save_file

    target = getattr(torch, dtype)
    tensors = load_file(str(src))
    cast = {k: v.to(target) if v.is_floating_point() else v for k, v in tensors.items()}
    tmp = _tmp(dst)
    save_file({k: v.contiguous() for k, v in cast.items()}, str(tmp), metadata={"format": "pt"})
    tmp.replace(dst)


def round_adapter(folder: Path, dtype: str | None) -> bool:
    """Round an adapter folder's weights to ``dtype`` in place (None: leave them); True when
    anything changed. Idempotent, so a resumed stage may call it again."""
    if dtype is None:
        return False
    path = Path(folder) / ADAPTER_FILE
    if tensor_dtypes(path) <= {dtype}:
        return False
    cast_safetensors(path, path, dtype)
    return True


def adapter_bytes(archive: Path, entry: dict[str, Any],
                  files: dict[str, Any] | None = None) -> bytes:
    """The adapter file a manifest entry stores, as packed (16 bits): the stored file, or for a
    stacked adapter its tail joined onto the adapter it stacks (looked up in the manifest of the
    archive that holds the entry; ``files``: the entries of ``archive`` being packed, before its
    manifest is written)."""
    from safetensors.torch import load, load_file, save

    if "stacked_on" not in entry:
        return stored_path(archive, entry).read_bytes()
    holder = _holder(archive, entry)
    if files is None or "archive" in entry:
        files = _read_manifest(holder)["files"]
    first_entry = files.get(entry["stacked_on"])
    if first_entry is None:
        raise ArchiveError(f"{holder / MANIFEST}: {entry['stored']} stacks "
                           f"{entry['stacked_on']}, which the archive does not list: the "
                           "archive is incomplete (pack it again from the run)")
    first = load(adapter_bytes(holder, first_entry, files))
    tail = load_file(str(stored_path(archive, entry)))
    return save(stacked_adapters.join(first, tail, entry["scale"]), metadata=entry.get("metadata"))


def _store(src: Path, rel: str, target: Path, entry: dict[str, Any], adapter_dtype: str) -> None:
    """Write ``src``'s stored form (gzipped JSON, 16-bit adapter, or a copy) to ``target``."""
    if src.name == ADAPTER_FILE:
        dtypes = tensor_dtypes(src)
        entry["dtype"] = "/".join(sorted(dtypes))
        if dtypes <= set(SIXTEEN_BITS):
            _copy(src, target)
        else:
            cast_safetensors(src, target, adapter_dtype)
            entry["rounded_to"] = adapter_dtype  # lossy: see the module docstring
    elif rel.endswith(GZIPPED):
        _gzip(src, target)
    else:
        _copy(src, target)


def _stack(dest: Path, files: dict[str, Any], rel: str) -> bool:
    """Store own adapter ``rel`` (stored whole) as its tail where it stacks another adapter of
    the archive exactly; True when it now does."""
    from safetensors import safe_open
    from safetensors.torch import load_file, save_file

    entry = files[rel]
    whole_path = stored_path(dest, entry)
    whole = load_file(str(whole_path))
    for other in sorted(files):
        theirs = files[other]
        if other == rel or not other.endswith(f"/{ADAPTER_FILE}") or "stacked_on" in theirs:
            continue
        config = files.get(f"{other.rsplit('/', 1)[0]}/{CONFIG_FILE}")
        if config is None:
            continue
        scale = stacked_adapters.scale_of(read_json(stored_path(dest, config), dict))
        first = load_file(str(stored_path(dest, theirs)))
        tail = None if scale is None else stacked_adapters.split(whole, first, scale)
        if tail is None:
            continue
        with safe_open(str(whole_path), framework="pt") as fh:
            metadata = fh.metadata()
        candidate = {**entry, "stored": f"{rel.rsplit('/', 1)[0]}/{TAIL_FILE}",
                     "stacked_on": other, "scale": scale, "metadata": metadata}
        target = dest / candidate["stored"]
        tmp = _tmp(target)
        save_file(tail, str(tmp), metadata=metadata)
        tmp.replace(target)
        if adapter_bytes(dest, candidate, files) != whole_path.read_bytes():
            target.unlink()  # the join would not give the file back bit for bit: keep it whole
            continue
        whole_path.unlink()
        files[rel] = candidate
        return True
    return False


def pack(run: Path, dest: Path, adapter_dtype: str = "float16",
         say: Callable[[str], None] | None = None, base: Path | None = None) -> PackResult:
    """Bring archive ``dest`` up to date with run folder ``run``; with ``base`` (another
    archive, e.g. the source of a branch), files the base holds unchanged are referenced, not
    stored again."""
    run, dest = Path(run), Path(dest)
    if adapter_dtype not in SIXTEEN_BITS:
        raise ArchiveError(f"adapter_dtype={adapter_dtype!r}: choose float16 or bfloat16")
    if not run.is_dir():
        raise ArchiveError(f"run folder not found: {run} (pass the --out folder of a run)")
    if dest.exists() and any(dest.iterdir()) and not is_archive(dest):
        raise ArchiveError(f"{dest} exists and is not an mctsep archive (no {MANIFEST}): "
                           "choose an empty or new folder")
    if base is not None and not is_archive(base):
        raise ArchiveError(f"--base {base}: not an mctsep archive (no {MANIFEST}); pass the "
                           "archive the run was branched from")
    if base is not None and Path(base).resolve() == dest.resolve():
        raise ArchiveError(f"--base {base} is the archive being packed: pass the source's")
    last: dict[str, Any] = _read_manifest(dest) if is_archive(dest) else {}
    old: dict[str, Any] = last.get("files", {})
    shared_from: dict[str, Any] = {} if base is None else _read_manifest(base)["files"]
    files: dict[str, Any] = {}
    fresh: list[str] = []  # written by this pack
    written = unchanged = shared = 0
    for src in _sources(run):
        rel = src.relative_to(run).as_posix()
        stat = src.stat()
        entry: dict[str, Any] = {"stored": _stored_name(rel), "size": stat.st_size,
                                 "mtime_ns": stat.st_mtime_ns}
        before = old.get(rel)
        if (before and before["size"] == entry["size"] and before["mtime_ns"] == entry["mtime_ns"]
                and stored_path(dest, before).is_file()):
            files[rel] = before
            unchanged += 1
            continue
        theirs = shared_from.get(rel)
        if base is not None and theirs and theirs["size"] == entry["size"] \
                and theirs["mtime_ns"] == entry["mtime_ns"]:
            held = stored_path(base, theirs)
            if held.is_file() and _same_as_stored(src, rel, base, theirs):
                holder = _holder(base, theirs).resolve()  # a base's base: the one that holds it
                files[rel] = {**theirs, "archive": os.path.relpath(holder, dest.resolve())}
                shared += 1
                continue
        target = dest / entry["stored"]
        target.parent.mkdir(parents=True, exist_ok=True)
        _store(src, rel, target, entry, adapter_dtype)
        files[rel] = entry
        fresh.append(rel)
        written += 1
    for rel, entry in list(files.items()):  # a kept stacked adapter whose first half changed
        if "stacked_on" in entry and "archive" not in entry \
                and files.get(entry["stacked_on"]) != old.get(entry["stacked_on"]):
            whole = {k: entry[k] for k in ("size", "mtime_ns")} | {"stored": _stored_name(rel)}
            _store(run / rel, rel, dest / whole["stored"], whole, adapter_dtype)
            files[rel] = whole
            fresh.append(rel)
            written += 1
    # only adapters written now: one stored earlier may be referenced by a branch's archive
    # under its stored name, which restacking it would take away
    for rel in fresh:
        if rel.endswith(f"/{ADAPTER_FILE}"):
            _stack(dest, files, rel)
    own = [e for e in files.values() if "archive" not in e]
    stored = {e["stored"] for e in own}
    removed = 0
    for entry in old.values():  # this archive's own files no entry stores any more
        if "archive" not in entry and entry["stored"] not in stored:
            (dest / entry["stored"]).unlink(missing_ok=True)
            removed += 1
    manifest: dict[str, Any] = {"format": FORMAT, "run": str(run), "files": files}
    if len(own) < len(files):  # the base as given now, or as the last pack recorded it
        named = last.get("base") if base is None else os.path.relpath(Path(base).resolve(),
                                                                      dest.resolve())
        manifest = {**manifest, "format": FORMAT_WITH_BASE, "base": named}
    write_json(dest / MANIFEST, manifest, indent=1)
    remember(run, dest)
    size = sum((dest / e["stored"]).stat().st_size for e in own)
    if say is not None and written + removed:
        say(f"archived {run} -> {dest}: {written} files written, {unchanged} unchanged, "
            f"{shared} in the base archive, {size / 2**20:.1f} MB")
    return PackResult(written, unchanged, removed, size, shared)


def recorded_run(dest: Path) -> Path:
    """The run folder an archive was packed from (relative paths are the packer's cwd's)."""
    return Path(read_json(Path(dest) / MANIFEST, dict)["run"])


def unpack(dest: Path, run: Path, only: str | None = None, link: bool = True) -> int:
    """Restore run folder ``run`` from archive ``dest``; returns the files written.

    A file the run folder already holds, as new as the packed one or newer, is kept: a run
    folder that went on after the last pack (the same machine) is never set back. Adapters come
    back in the dtype they were trained in. ``only``: restore just the files under this
    run-relative folder ("iter_0/adapter"), as the demo takes a reference run's adapters
    without its megabytes of trees. ``link``: record ``dest`` as the run's archive
    (``remember``), so a resume in place packs back into it; False for a copy that becomes
    another run (a branch) or a scratch folder, which must never pack over ``dest``.
    """
    dest, run = Path(dest), Path(run)
    if not is_archive(dest):
        raise ArchiveError(f"{dest} is not an mctsep archive (no {MANIFEST}): pack one with "
                           "`mctsep archive pack RUN DEST`")
    manifest = _read_manifest(dest)
    written = 0
    name = None if only is None else only.strip("/")
    for rel, entry in manifest["files"].items():
        if name is not None and rel != name and not rel.startswith(f"{name}/"):
            continue
        src, target = stored_path(dest, entry), run / rel
        if not src.is_file():
            raise ArchiveError(f"{src} is listed in {dest / MANIFEST} but missing: the archive "
                               "(or the base archive it names) is incomplete (check it out "
                               "again, or pack it again from the run)")
        if target.is_file() and target.stat().st_mtime_ns >= entry["mtime_ns"]:
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        if "stacked_on" in entry:
            _write_adapter(adapter_bytes(dest, entry), target, entry)
        elif "rounded_to" in entry:
            cast_safetensors(src, target, entry["dtype"])
        elif entry["stored"] != rel:
            _gunzip(src, target)
        else:
            _copy(src, target)
        # the packed mtime back, so the next pack sees the file unchanged and rewrites nothing
        os.utime(target, ns=(entry["mtime_ns"], entry["mtime_ns"]))
        written += 1
    if link and name is None:  # a whole run, not the demo's pick of a reference's adapters
        remember(run, dest)
    return written


def _write_adapter(data: bytes, target: Path, entry: dict[str, Any]) -> None:
    """A joined stacked adapter to ``target``, back in its trained dtype where it was rounded;
    ``target`` appears only whole and in that dtype (a killed unpack leaves no 16-bit copy that
    the next unpack would take as restored)."""
    joined = target.with_name(f".{target.name}.joined")
    joined.write_bytes(data)
    try:
        if "rounded_to" in entry:
            cast_safetensors(joined, target, entry["dtype"])
        else:
            joined.replace(target)
    finally:
        joined.unlink(missing_ok=True)


def remember(run: Path, dest: Path) -> None:
    """Record in run folder ``run`` that archive ``dest`` holds it (relative to the run, so a
    checkout moved whole keeps the link)."""
    with atomic_open(Path(run) / POINTER) as fh:
        fh.write(os.path.relpath(Path(dest).resolve(), Path(run).resolve()) + "\n")


def remembered(run: Path) -> Path | None:
    """The archive run folder ``run`` was last packed into or unpacked from, where it is still
    one; None for a run never archived. Why: a run resumed in place (``--resume RUN``) after
    one resumed from its archive would otherwise stop packing without a word."""
    pointer = Path(run) / POINTER
    try:
        dest = (Path(run) / pointer.read_text().strip()).resolve()
    except (OSError, ValueError):
        return None
    return Path(os.path.relpath(dest)) if is_archive(dest) else None


def archived_folder(path: Path) -> tuple[Path, str] | None:
    """(archive, run-relative folder) where ``path`` lies inside an archive, else None."""
    path = Path(path).expanduser().absolute()
    for parent in path.parents:
        if is_archive(parent):
            return parent, path.relative_to(parent).as_posix()
    return None


def usable_adapter(path: Path, cache: Path | None = None) -> Path:
    """``path`` where it is an adapter folder as PEFT saved it; where it is one inside an
    archive (``results/<date>-<name>/run/iter_0/adapter``, its config gzipped there), the folder
    unpacked whole, once, into ``<cache>/adapters/<digest>/`` (``core.cache_dir``; the digest is
    of the stored bytes, so two archives of one adapter share it and an edited one does not).
    Why: the acceptance of a committed run is that ``mctsep eval --adapter results/.../adapter``
    re-evaluates a stage on a fresh clone, and PEFT reads no gzipped config."""
    path = Path(path).expanduser()
    if (path / CONFIG_FILE).is_file() or not (path / f"{CONFIG_FILE}.gz").is_file():
        return path  # a plain folder, or not an adapter at all: loading says what is missing
    found = archived_folder(path)
    if found is None:
        return path
    archive, rel = found
    entries = _read_manifest(archive)["files"]
    mine = sorted(k for k in entries if k.startswith(f"{rel}/"))
    digest = hashlib.sha256()
    for name in mine:
        stored = stored_path(archive, entries[name])
        if not stored.is_file():
            raise ArchiveError(f"{stored} is listed in {MANIFEST} but missing: the archive is "
                               "incomplete (check it out again)")
        digest.update(f"{name}\n".encode())
        digest.update(adapter_bytes(archive, entries[name]) if "stacked_on" in entries[name]
                      else stored.read_bytes())
    dest = (cache or cache_dir()) / "adapters" / digest.hexdigest()[:16]
    return unpack_folder(archive, rel, dest)


def unpack_folder(archive: Path, rel: str, dest: Path) -> Path:
    """The archive's folder ``rel`` (``iter_0/adapter``) as folder ``dest``, whole or not at all:
    unpacked into a hidden pending name beside ``dest`` and renamed into place last, so an
    existing ``dest`` is complete (a killed process unpacks again, never loads half of one).
    Returns ``dest``; one already there is taken as it is."""
    if dest.is_dir():
        return dest
    pending = dest.with_name(f".{dest.name}.{os.getpid()}.pending")
    shutil.rmtree(pending, ignore_errors=True)
    try:
        unpack(archive, pending, only=rel)
        dest.parent.mkdir(parents=True, exist_ok=True)
        try:
            (pending / rel).rename(dest)
        except OSError:  # another process put it there first: theirs is as whole as ours
            if not dest.is_dir():
                raise
    finally:  # a failed unpack leaves nothing half-written behind either
        shutil.rmtree(pending, ignore_errors=True)
    return dest
