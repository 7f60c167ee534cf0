"""Where a run keeps its files. One module, so the loop, the report and the tests agree.

    <run>/config.yaml                 the resolved RunConfig
    <run>/eval_base/                  evaluation of the untrained model (episodes/, eval.json)
    <run>/iter_0/expert_sft.jsonl     D_expert as SFT rows (a visual environment's frames in
                                      iter_0/frames/<sha>.png, named relative to the file)
    <run>/iter_0/adapter/             LoRA after imitation learning (phase 1)
    <run>/iter_0/sft_log.json         TRL log_history of that SFT
    <run>/iter_0/eval/                evaluation after phase 1
    <run>/iter_<i>/search/            `mctsep search` output: trees/, frames/ (visual
                                      environments), trajectories.jsonl, sft.jsonl (B),
                                      dpo.jsonl (P), summary.json
    <run>/iter_<i>/dpo_train.jsonl    P rows used for DPO; dpo_heldout.jsonl the held-out ones
    <run>/iter_<i>/adapter_sft/       LoRA after SFT on B;  sft_log.json
    <run>/iter_<i>/adapter/           LoRA after DPO on P;  dpo_log.json
    <run>/iter_<i>/preference.json    held-out preference accuracy / margin before and after DPO
    <run>/iter_<i>/eval_sft/          evaluation after SFT on B, before DPO (loop.eval_sft_on_b)
    <run>/iter_<i>/eval/              evaluation of the iteration's final policy
    <run>/ablation/without_b/         the paper's "w/o B" row (loop.eval_without_b): adapter/
                                      (DPO on iteration 1's dpo_train.jsonl from iter_0/adapter,
                                      no SFT on B), dpo_log.json, preference.json, eval/
    <run>/timings.json                wall seconds per stage, summed over resumed attempts
    <run>/report.html, plots/, trees/ drawn from the files above by `mctsep report`

A stage is done when its last file exists (adapters and JSON files are written atomically), so
a killed run resumes at the first missing one. A training stage trains into ``.<name>.pending``
beside its adapter (``iter_<i>/.adapter.pending``; complete, already renamed into place), writes
its logs and metrics, and renames it to ``<name>/`` last. ``settings.json`` and ``.lock`` are the
folder's (``core.folder``).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RunLayout:
    root: Path

    @property
    def config(self) -> Path:
        return self.root / "config.yaml"

    @property
    def timings(self) -> Path:
        """Wall seconds per stage, summed over the attempts that ran it (``pipeline.stage``)."""
        return self.root / "timings.json"

    @property
    def eval_base(self) -> Path:
        return self.root / "eval_base"

    def iteration(self, i: int) -> Path:
        return self.root / f"iter_{i}"

    def search(self, i: int) -> Path:
        return self.iteration(i) / "search"

    def adapter(self, i: int) -> Path:
        """The policy at the end of iteration i (iteration 0: after expert SFT)."""
        return self.iteration(i) / "adapter"

    def adapter_sft(self, i: int) -> Path:
        return self.iteration(i) / "adapter_sft"

    def eval(self, i: int) -> Path:
        return self.iteration(i) / "eval"

    def eval_sft(self, i: int) -> Path:
        return self.iteration(i) / "eval_sft"

    @property
    def without_b(self) -> Path:
        """The "w/o B" ablation's folder: outside every ``iter_<i>``, whose files are the loop's."""
        return self.root / "ablation" / "without_b"

    @property
    def adapter_without_b(self) -> Path:
        """Iteration 1's DPO on P started from the expert-SFT adapter, skipping SFT on B."""
        return self.without_b / "adapter"

    @property
    def eval_without_b(self) -> Path:
        return self.without_b / "eval"

    def iterations(self) -> list[int]:
        found = []
        for p in self.root.glob("iter_*"):
            suffix = p.name.removeprefix("iter_")
            if suffix.isdigit():
                found.append(int(suffix))
        return sorted(found)
