"""The transformers backend of :class:`~mctsep.policy.base.Policy`, built for MCTS's call pattern.

A prior call costs, instead of one full forward per candidate:

1. one prefill of the prompt's tokens that no cached prefix covers (``policy/cache.py``): along a
   trajectory or down a tree that is only the new action + observation + candidate list;
2. one forward of all candidate continuations on top of that prefix. ``scoring="batched"``
   expands the prompt cache along the batch (``DynamicCache.batch_repeat_interleave``) and
   right-pads the candidates under a 2D mask; ``scoring="packed"`` (default) puts all candidates
   in a single row under a tree-attention 4D mask, so the prompt's K/V are never copied per
   candidate. Both give the same numbers; packed is faster on CPU (benchmarks/policy_speed.py).

Scoring (the paper's pi_theta(a|s)): the continuation of a candidate is its tokens followed by the
assistant's end-of-turn token (``PromptRenderer.continuation_ids``), so a candidate that is a
prefix of another ("go to drawer 1" / "go to drawer 10") is not credited with the longer one's
mass. Its score is the MEAN token log-probability (length normalisation, ``action_score="mean"``)
or the SUM (the model's log-probability of the whole action, what SFT and DPO optimise:
``action_score="sum"``); the prior is the softmax of the scores over the candidates. The result
equals scoring every candidate with its own full forward and no cache
(tests/policy/test_hf_policy.py, 1e-4 in float32).

Not thread-safe: one policy object per search thread/process.
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable, Sequence
from pathlib import Path

import torch
from transformers import DynamicCache, GenerationConfig, PreTrainedModel, PreTrainedTokenizerBase

from mctsep.config import PolicyConfig
from mctsep.core.state import State
from mctsep.policy.backends.hf.batched import (
    Prompt,
    candidate_trie,
    forward_many,
    trie_sums,
)
from mctsep.policy.backends.hf.cache import PrefixCache, fork, prefill, supports_prefix_reuse
from mctsep.policy.backends.hf.scoring import (
    action_scores,
    first_token_ids,
    logprobs_in_chunks,
    packed_rest,
    softmax,
    summed_logprobs,
    yes_share,
)
from mctsep.policy.base import PolicyStats, greedy
from mctsep.policy.prompts import CRITIC_QUESTION, SYSTEM_PROMPT, PromptRenderer

# Case variants of the critic's answer; each contributes its first token ("YES" would add "Y").
YES_WORDS = ("yes", "Yes")
NO_WORDS = ("no", "No")
_DEFAULTS = PolicyConfig()
_HF = _DEFAULTS.hf


class HFPolicy:
    """prior / act / critic / generate on a local transformers causal LM."""

    def __init__(
        self,
        model: PreTrainedModel,
        tokenizer: PreTrainedTokenizerBase,
        *,
        history_window: int | None = _DEFAULTS.history_window,
        history_tokens: int | None = _DEFAULTS.history_tokens,
        list_candidates: bool = _DEFAULTS.list_candidates,
        cache_entries: int = _HF.cache_entries,
        cache_mb: float | None = _HF.cache_mb,
        score_batch: int = _HF.score_batch,
        scoring: str = _HF.scoring,
        action_score: str = _DEFAULTS.action_score,
        max_new_tokens: int = _DEFAULTS.max_new_tokens,
        critic_question: str = CRITIC_QUESTION,
        system_prompt: str | None = None,
        text_proposals: int = _DEFAULTS.text_proposals,
        proposal_temperature: float = _DEFAULTS.proposal_temperature,
        critic_policy: HFPolicy | None = None,
        stats: PolicyStats | None = None,
    ) -> None:
        self.model = model
        self.tokenizer = tokenizer
        self.renderer = PromptRenderer(
            tokenizer,
            history_window=history_window,
            list_candidates=list_candidates,
            system_prompt=SYSTEM_PROMPT if system_prompt is None else system_prompt,
            history_tokens=history_tokens,
        )
        self.text_proposals = text_proposals
        self.proposal_temperature = proposal_temperature
        self._rng_devices = [model.device.index or 0] if model.device.type == "cuda" else []
        self.cache = PrefixCache(cache_entries, cache_mb)
        self.reuse = supports_prefix_reuse(model.config)
        self.score_batch = score_batch
        # the packed layout feeds a prefix shared by candidates once (off: once per candidate,
        # for benchmarks/search_speed.py's before-and-after)
        self.share_prefixes = True
        if scoring not in ("packed", "batched"):
            raise ValueError(f"scoring must be 'packed' or 'batched', got {scoring!r}")
        # A custom 4D mask reaches eager/sdpa attention as is; other kernels get the batch layout.
        attention = getattr(model.config, "_attn_implementation", "sdpa")
        self.scoring = scoring if attention in ("eager", "sdpa") else "batched"
        if action_score not in ("mean", "sum"):
            raise ValueError(f"action_score must be 'mean' or 'sum', got {action_score!r}")
        self.action_score = action_score
        self.max_new_tokens = max_new_tokens
        self.critic_question = critic_question
        self.stats = stats if stats is not None else PolicyStats()
        self.critic_policy = critic_policy
        self.device = next(model.parameters()).device
        pad = tokenizer.pad_token_id
        self.pad_id = int(pad if pad is not None else self.renderer.end_of_turn_ids[-1])
        self._yes_ids = first_token_ids(tokenizer, YES_WORDS, self.device)
        self._no_ids = first_token_ids(tokenizer, NO_WORDS, self.device)

    @property
    def dtype(self) -> str:
        """The weights' dtype as it ran ('auto' resolved), for result files' metadata."""
        return str(self.model.dtype).removeprefix("torch.")

    @classmethod
    def identity(cls, config: PolicyConfig) -> dict[str, str | None]:
        """What identifies the weights of ``config`` wherever they lie (output fingerprints)."""
        from mctsep.policy.backends.hf.loading import adapter_identity, model_identity

        return {
            "model": model_identity(config.model),
            "adapter": adapter_identity(config.adapter) if config.adapter else None,
            "critic_model": model_identity(config.critic_model) if config.critic_model else None,
        }

    @classmethod
    def model_path(cls, config: PolicyConfig) -> Path:
        """The base model's folder (None: the converted default SmolLM2)."""
        from mctsep.policy.backends.hf.loading import resolve_model_path

        return resolve_model_path(config.model)

    @classmethod
    def renderer(cls, config: PolicyConfig) -> PromptRenderer:
        """The prompts ``config``'s policy would see, without loading its weights: training
        rows are rendered with it, so they are the policy's own prompts."""
        from transformers import AutoTokenizer

        from mctsep.policy.backends.hf.loading import resolve_model_path

        tokenizer = AutoTokenizer.from_pretrained(resolve_model_path(config.model),
                                                  local_files_only=True)
        return PromptRenderer(tokenizer, history_window=config.history_window,
                              list_candidates=config.list_candidates,
                              history_tokens=config.history_tokens,
                              system_prompt=config.system_prompt or SYSTEM_PROMPT)

    @classmethod
    def from_config(cls, config: PolicyConfig) -> HFPolicy:
        """Load ``config.model`` (None: the default SmolLM2) and, if set, the critic model."""
        from mctsep.policy.backends.hf.loading import load_model

        stats = PolicyStats()
        common = {
            "history_window": config.history_window,
            "history_tokens": config.history_tokens,
            "list_candidates": config.list_candidates,
            "cache_entries": config.hf.cache_entries,
            "cache_mb": config.hf.cache_mb,
            "score_batch": config.hf.score_batch,
            "scoring": config.hf.scoring,
            "action_score": config.action_score,
            "max_new_tokens": config.max_new_tokens,
            "text_proposals": config.text_proposals,
            "proposal_temperature": config.proposal_temperature,
            "system_prompt": config.system_prompt,
            "critic_question": config.critic_question,
            "stats": stats,
        }
        critic = None
        if config.critic_model is not None:
            loaded_critic = load_model(config.critic_model, None, config.device, config.dtype)
            critic = cls(loaded_critic.model, loaded_critic.tokenizer, **common)
        loaded = load_model(config.model, config.adapter, config.device, config.dtype)
        return cls(loaded.model, loaded.tokenizer, critic_policy=critic, **common)

    @classmethod
    def from_pretrained(cls, model: str | Path | None = None, **kwargs: object) -> HFPolicy:
        """Convenience: ``HFPolicy.from_pretrained()`` is the default model with defaults."""
        return cls.from_config(PolicyConfig(model=None if model is None else str(model), **kwargs))

    # -- Policy protocol ---------------------------------------------------------------------

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        if len(candidates) == 1:  # the softmax of one score: no model call needed
            self.stats.prior_calls += 1
            return [1.0]
        return softmax(self.scores(state, candidates))

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return greedy(self.prior(state, candidates), candidates)

    def critic(self, state: State) -> float:
        """sigmoid(log P(yes) - log P(no)) for the first reply token after the critic question.

        Both sides sum the case variants ("yes", "Yes"), as the model may capitalise.
        """
        if self.critic_policy is not None:
            return self.critic_policy.critic(state)
        self.stats.critic_calls += 1
        ids = self.renderer.prompt_ids(state, None, question=self.critic_question)
        _, logits = self._prefill(ids, checkpoints=(len(self.renderer.prefix_ids(state)),))
        return self._yes_share(logits)

    def generate(self, state: State, max_new_tokens: int | None = None) -> str:
        """Greedy free text (no candidate list), decoded until end-of-turn or the token limit."""
        return self._replies(state, 1, None, max_new_tokens)[0]

    def propose(self, state: State) -> list[str]:
        """``text_proposals`` free-text replies: the greedy one, then samples at
        ``proposal_temperature`` whose seed is the prompt's own tokens, so a state always gets
        the same proposals (the search memoises them, and a rerun repeats them)."""
        if self.text_proposals <= 0:
            return []
        found = [self.generate(state)]
        if self.text_proposals > 1:
            ids = self.renderer.prompt_ids(state, None)
            seed = int.from_bytes(hashlib.sha256(repr(ids).encode()).digest()[:8], "little")
            found += self._replies(state, self.text_proposals - 1, seed)
        return found

    def _replies(
        self, state: State, n: int, seed: int | None, max_new_tokens: int | None = None
    ) -> list[str]:
        """``n`` replies to ``state``: greedy when ``seed`` is None, else sampled under it (the
        global torch RNG is forked, so nothing else's randomness moves)."""
        self.stats.generate_calls += 1
        limit = self.max_new_tokens if max_new_tokens is None else max_new_tokens
        ids = self.renderer.prompt_ids(state, None)
        kv, _ = self._prefill(ids, checkpoints=(len(self.renderer.prefix_ids(state)),))
        stop = [*self.renderer.stop_ids]
        if self.tokenizer.eos_token_id is not None and self.tokenizer.eos_token_id not in stop:
            stop.append(self.tokenizer.eos_token_id)
        config = GenerationConfig(
            do_sample=seed is not None,
            temperature=self.proposal_temperature if seed is not None else None,
            top_k=0 if seed is not None else None,  # plain sampling from the model's softmax
            max_new_tokens=limit,
            eos_token_id=stop or None,
            pad_token_id=self.pad_id,
        )
        input_ids = torch.tensor([ids], device=self.device)
        replies = []
        for i in range(n):
            # generate() needs at least one uncached input token: hand it the prompt's cache
            # minus the last token (a view, no copy) and let it recompute that one position.
            resume = fork(kv)
            resume.crop(-1)
            with torch.inference_mode(), torch.random.fork_rng(devices=self._rng_devices):
                if seed is not None:
                    torch.manual_seed((seed + i) % 2**63)
                out = self.model.generate(
                    input_ids=input_ids,
                    attention_mask=torch.ones_like(input_ids),
                    past_key_values=resume,
                    generation_config=config,
                )
            new = out[0, len(ids) :].tolist()
            self.stats.forwards += len(new)
            self.stats.tokens_generated += len(new)
            while new and new[-1] in stop:
                new.pop()
            replies.append(self.tokenizer.decode(new, skip_special_tokens=True).strip())
        return replies

    # -- scoring -----------------------------------------------------------------------------

    def scores(self, state: State, candidates: Sequence[str]) -> list[float]:
        """Each candidate's score as the assistant's reply: its mean or summed token
        log-probability (``action_score``)."""
        return action_scores(self.action_logprobs(state, candidates), self.action_score)

    def action_logprobs(
        self, state: State, candidates: Sequence[str]
    ) -> list[tuple[float, int]]:
        """(summed log-probability, token count) of each candidate's continuation: both
        scores from one forward (benchmarks/prior_scoring.py compares them)."""
        if not candidates:
            raise ValueError("prior() needs at least one candidate")
        self.stats.prior_calls += 1
        ids = self.renderer.prompt_ids(state, candidates)
        kv, last_logits = self._prefill(ids, checkpoints=(len(self.renderer.prefix_ids(state)),))
        continuations = [self.renderer.continuation_ids(c) for c in candidates]
        return logprobs_in_chunks(continuations, self.score_batch,
                                  lambda chunk: self._score_batch(kv, last_logits, chunk))

    def _score_batch(
        self, kv: DynamicCache, last_logits: torch.Tensor, continuations: list[list[int]]
    ) -> list[float]:
        """Summed log-probs of ``continuations`` after the prompt held in ``kv``, in one forward.

        The first token of each continuation is scored with the prompt's last logits, so only
        each continuation minus its last token is fed to the model.
        """

        def rest() -> list[float]:
            self.stats.forwards += 1
            if self.scoring == "packed":
                return self._rest_packed(kv, continuations)
            return self._rest_batched(kv, continuations)

        return summed_logprobs(last_logits, continuations, rest)

    def _rest_batched(self, kv: DynamicCache, continuations: list[list[int]]) -> list[float]:
        """Candidates as a batch: the prompt cache repeated along the batch, right-padded rows.

        Right padding means a real token only ever attends to real tokens; the 2D mask covers the
        padding anyway. Costs batch x prompt-length K/V copies in every layer.
        """
        batch, prompt_len = len(continuations), kv.get_seq_length()
        width = max(len(c) for c in continuations) - 1
        self.stats.tokens_scored += sum(len(c) - 1 for c in continuations)
        inputs = torch.full((batch, width), self.pad_id, dtype=torch.long)
        targets = torch.zeros((batch, width), dtype=torch.long)
        real = torch.zeros((batch, width), dtype=torch.bool)
        for i, c in enumerate(continuations):
            n = len(c) - 1
            inputs[i, :n] = torch.tensor(c[:-1])
            targets[i, :n] = torch.tensor(c[1:])
            real[i, :n] = True
        mask = torch.cat([torch.ones((batch, prompt_len), dtype=torch.long), real.long()], dim=1)
        expanded = fork(kv)
        expanded.batch_repeat_interleave(batch)
        with torch.inference_mode():
            logits = self.model(
                input_ids=inputs.to(self.device),
                attention_mask=mask.to(self.device),
                past_key_values=expanded,
                use_cache=True,
            ).logits.float()
        targets, real = targets.to(self.device), real.to(self.device)
        picked = logits.gather(-1, targets.unsqueeze(-1)).squeeze(-1) - logits.logsumexp(-1)
        return (picked * real).sum(-1).tolist()

    def _rest_packed(self, kv: DynamicCache, continuations: list[list[int]]) -> list[float]:
        """Candidates packed into ONE row on top of the prompt cache (tree attention).

        The row holds the candidates' token trie (``batched.candidate_trie``): a prefix that
        several candidates share ("go to countertop" before " 1", " 2", ...) is fed once (with
        ``share_prefixes`` off, each candidate has its own copy, the layout before issue #17).
        Each position sees the whole prompt and its own ancestors in the trie (a 4D additive
        mask, which transformers passes to eager/sdpa attention as is) and gets the position it
        would have right after the prompt, so every candidate's log-probabilities are those of
        the batched layout; the prompt's K/V are not copied once per candidate either: on CPU
        this is several times faster (benchmarks/policy_speed.py). Returns each candidate's
        summed log-probability after its first token.
        """
        rest, total = packed_rest(self.model, kv, continuations, share=self.share_prefixes,
                                  start=kv.get_seq_length(), device=self.device)
        self.stats.tokens_scored += total
        return rest

    # -- many prompts in one forward (search.lockstep) -----------------------------------------

    def prior_many(self, asks: Sequence[tuple[State, Sequence[str]]]) -> list[list[float]]:
        """``[prior(state, candidates) for ...]`` in one forward (``batched``), equal to it up
        to float32 rounding."""
        found: list[list[float] | None] = [None] * len(asks)
        prompts, rows = [], []
        for i, (state, candidates) in enumerate(asks):
            if not candidates:
                raise ValueError("prior() needs at least one candidate")
            self.stats.prior_calls += 1
            if len(candidates) == 1:
                found[i] = [1.0]
                continue
            continuations = [self.renderer.continuation_ids(c) for c in candidates]
            prompts.append(Prompt(self.renderer.prompt_ids(state, candidates),
                                  (len(self.renderer.prefix_ids(state)),),
                                  candidate_trie(continuations, self.share_prefixes)))
            rows.append((i, continuations))
        if prompts:
            for (i, continuations), p, out in zip(rows, prompts, forward_many(self, prompts),
                                                  strict=True):
                sums = trie_sums(out.last_logits, out.node_logits, p.trie, continuations)
                lengths = [len(c) for c in continuations]
                found[i] = softmax(action_scores(list(zip(sums, lengths, strict=True)),
                                                 self.action_score))
        return [f for f in found if f is not None]

    def critic_many(self, states: Sequence[State]) -> list[float]:
        """``[critic(state) for ...]`` in one forward."""
        if self.critic_policy is not None:
            return self.critic_policy.critic_many(states)
        self.stats.critic_calls += len(states)
        prompts = [Prompt(self.renderer.prompt_ids(s, None, question=self.critic_question),
                          (len(self.renderer.prefix_ids(s)),)) for s in states]
        return [self._yes_share(out.last_logits) for out in forward_many(self, prompts)]

    def _yes_share(self, logits: torch.Tensor) -> float:
        return yes_share(logits, self._yes_ids, self._no_ids)

    # -- prefill with reuse ------------------------------------------------------------------

    def _prefill(
        self, ids: list[int], checkpoints: Iterable[int] = ()
    ) -> tuple[DynamicCache, torch.Tensor]:
        """KV cache and last-position logits for ``ids``, prefilling only what is not cached
        (``cache.prefill``: the returned cache belongs to the prefix cache, fork it before
        extending it; every checkpoint gets an entry of its own)."""

        def run(start: int, kv: DynamicCache, keep: torch.Tensor) -> torch.Tensor:
            return self.model(
                input_ids=torch.tensor([ids[start:]], device=self.device),
                past_key_values=kv,
                use_cache=True,
                logits_to_keep=keep,
            ).logits[0].float()

        return prefill(self.cache if self.reuse else None, ids, run, stats=self.stats,
                       config=self.model.config, device=self.device, checkpoints=checkpoints)


    def reset_cache(self) -> None:
        """Drop every cached prefix (e.g. after the weights changed)."""
        self.cache.clear()
        if self.critic_policy is not None:
            self.critic_policy.reset_cache()
