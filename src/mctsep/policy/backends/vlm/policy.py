"""A vision-language policy (transformers image-text-to-text, Qwen2-VL first) with the paper's
selective state representation (section 3.3; prompts: ``policy.multimodal``).

The model answers ``{"what_you_see": tau_t, "action": a_t}``. The search needs the two parts
separately, so each state is asked in two steps that share one prefill of its prompt:

* :meth:`VLMPolicy.describe`: the greedy note, generated after the reply's opening
  ``{"what_you_see": "`` and stopped at the closing quote (remembered per prompt: the search,
  the prior and the next state's prompt all need it, and it cannot change);
* :meth:`VLMPolicy.prior`: pi(a|s) over the candidates, each scored as the continuation
  ``", "action": "<a>"}`` + end of turn after the prompt, the opening and the note; summed or
  mean token log-probability (``policy.action_score``), softmax over candidates. The state's
  image is only in the prefix: it is prefilled once per state (``hf.cache.prefill``, whose key
  carries each image's digest), and the candidates are packed into one forward on top of it as
  a token trie (``hf.scoring.packed_rest``), at the positions Qwen2-VL's multimodal rotary
  embedding gives text after the prompt (``inputs``). The result equals one full forward per
  candidate with no cache, where the model positions everything itself
  (tests/policy/backends/vlm, 1e-4 in float32).

The critic is the text backend's: P("yes") vs P("no") as the reply's first token after the
critic question. ``generate``/``propose`` write whole replies and return their actions;
``respond`` reads a reply against the candidates (``policy.replies``, every outcome counted).

Not thread-safe: one policy object per search thread/process.
"""

from __future__ import annotations

import hashlib
import json
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any

import torch
from transformers import DynamicCache, PreTrainedModel

from mctsep.config import PolicyConfig
from mctsep.core.state import State
from mctsep.policy.backends.hf.cache import PrefixCache, fork, prefill, supports_prefix_reuse
from mctsep.policy.backends.hf.policy import NO_WORDS, YES_WORDS
from mctsep.policy.backends.hf.scoring import (
    action_scores,
    first_token_ids,
    logprobs_in_chunks,
    packed_rest,
    softmax,
    summed_logprobs,
    yes_share,
)
from mctsep.policy.backends.vlm.inputs import image_inputs, next_position, positions
from mctsep.policy.base import PolicyError, PolicyStats, greedy
from mctsep.policy.multimodal import (
    MULTIMODAL_SYSTEM_PROMPT,
    MultimodalPrompt,
    MultimodalRenderer,
    renderer_options,
)
from mctsep.policy.prompts import CRITIC_QUESTION
from mctsep.policy.replies import ActionMatch, Reply, count, parse_reply, read_reply

_DEFAULTS = PolicyConfig()
_HF = _DEFAULTS.hf
_JSON_TOKENS = 16  # a whole reply's budget beyond the note's and the action's: its JSON syntax
_NOTES_KEPT = 4096  # notes remembered (by a digest of their prompt's cache key)


def closing_quote(text: str) -> int | None:
    """Where the JSON string that ``text`` continues ends: its first unescaped quote."""
    escaped = False
    for i, char in enumerate(text):
        if escaped:
            escaped = False
        elif char == "\\":
            escaped = True
        elif char == '"':
            return i
    return None


def note_from(text: str) -> str:
    """The note a generated string body holds: up to its closing quote, JSON escapes undone."""
    end = closing_quote(text)
    body = text if end is None else text[:end]
    try:
        return str(json.loads(f'"{body}"')).strip()
    except ValueError:  # cut off inside an escape, or a raw control character
        return body.strip()


class VLMPolicy:
    """describe / prior / act / critic / generate on a local transformers vision-language model."""

    def __init__(
        self,
        model: PreTrainedModel,
        processor: Any,
        *,
        state_representation: str = _DEFAULTS.state_representation,
        history_window: int | None = _DEFAULTS.history_window,
        list_candidates: bool = _DEFAULTS.list_candidates,
        cache_entries: int = _HF.cache_entries,
        cache_mb: float | None = _HF.cache_mb,
        score_batch: int = _HF.score_batch,
        action_score: str = _DEFAULTS.action_score,
        max_new_tokens: int = _DEFAULTS.max_new_tokens,
        note_tokens: int = _DEFAULTS.note_tokens,
        critic_question: str = CRITIC_QUESTION,
        system_prompt: str | None = None,
        text_proposals: int = _DEFAULTS.text_proposals,
        proposal_temperature: float = _DEFAULTS.proposal_temperature,
        stats: PolicyStats | None = None,
    ) -> None:
        if action_score not in ("mean", "sum"):
            raise ValueError(f"action_score must be 'mean' or 'sum', got {action_score!r}")
        attention = getattr(model.config, "_attn_implementation", "sdpa")
        if attention not in ("eager", "sdpa"):
            raise PolicyError(f"the vlm backend scores candidates under a custom attention mask, "
                              f"which {attention} attention does not take: load the model with "
                              f"attn_implementation='sdpa' or 'eager'")
        self.model = model
        self.processor = processor
        self.tokenizer = processor.tokenizer
        self.renderer = MultimodalRenderer(
            processor, representation=state_representation, history_window=history_window,
            list_candidates=list_candidates,
            system_prompt=MULTIMODAL_SYSTEM_PROMPT if system_prompt is None else system_prompt,
        )
        self.cache = PrefixCache(cache_entries, cache_mb)
        self.reuse = supports_prefix_reuse(model.config)
        self.share_prefixes = True
        self.score_batch = score_batch
        self.action_score = action_score
        self.max_new_tokens = max_new_tokens
        self.note_tokens = note_tokens
        self.critic_question = critic_question
        self.text_proposals = text_proposals
        self.proposal_temperature = proposal_temperature
        self.stats = stats if stats is not None else PolicyStats()
        self.device = next(model.parameters()).device
        stop = list(self.renderer.stop_ids)
        if self.tokenizer.eos_token_id is not None and self.tokenizer.eos_token_id not in stop:
            stop.append(self.tokenizer.eos_token_id)
        self.stop_ids = frozenset(stop)
        self._yes_ids = first_token_ids(self.tokenizer, YES_WORDS, self.device)
        self._no_ids = first_token_ids(self.tokenizer, NO_WORDS, self.device)
        self._notes: OrderedDict[bytes, str] = OrderedDict()

    @property
    def dtype(self) -> str:
        """The weights' dtype as it ran ('auto' resolved), for result files' metadata."""
        return str(self.model.dtype).removeprefix("torch.")

    # -- construction ------------------------------------------------------------------------

    @classmethod
    def identity(cls, config: PolicyConfig) -> dict[str, str | None]:
        """What identifies the weights of ``config`` wherever they lie (output fingerprints)."""
        from mctsep.policy.backends.hf.loading import adapter_identity, folder_identity
        from mctsep.policy.backends.vlm.loading import model_folder

        return {
            "model": folder_identity(model_folder(config.model)),
            "adapter": adapter_identity(config.adapter) if config.adapter else None,
            "critic_model": None,
        }

    @classmethod
    def renderer(cls, config: PolicyConfig) -> MultimodalRenderer:
        """The prompts ``config``'s policy would see, from its processor alone (no weights)."""
        from mctsep.policy.backends.vlm.loading import load_processor, model_folder

        return MultimodalRenderer(load_processor(model_folder(config.model)),
                                  **renderer_options(config))

    @classmethod
    def model_path(cls, config: PolicyConfig) -> Path:
        """The base model's folder (the vlm backend has no built-in default)."""
        from mctsep.policy.backends.vlm.loading import model_folder

        return model_folder(config.model)

    @classmethod
    def from_config(cls, config: PolicyConfig) -> VLMPolicy:
        """Load ``config.model`` (a local image-text-to-text folder) and its processor."""
        from mctsep.policy.backends.vlm.loading import load_vlm

        if config.critic_model is not None:
            raise PolicyError("policy.critic_model is not supported by the vlm backend: leave it "
                              "unset (the policy answers the critic question)")
        options = renderer_options(config)  # refuses policy.history_tokens
        loaded = load_vlm(config.model, config.adapter, config.device, config.dtype)
        return cls(
            loaded.model, loaded.tokenizer,
            state_representation=options["representation"],
            history_window=options["history_window"], list_candidates=options["list_candidates"],
            system_prompt=options["system_prompt"],
            cache_entries=config.hf.cache_entries, cache_mb=config.hf.cache_mb,
            score_batch=config.hf.score_batch, action_score=config.action_score,
            max_new_tokens=config.max_new_tokens, note_tokens=config.note_tokens,
            critic_question=config.critic_question,
            text_proposals=config.text_proposals,
            proposal_temperature=config.proposal_temperature,
        )

    @classmethod
    def from_pretrained(cls, model: str | Path, **kwargs: object) -> VLMPolicy:
        return cls.from_config(PolicyConfig(backend="vlm", model=str(model), **kwargs))

    # -- Describer ---------------------------------------------------------------------------

    def describe(self, state: State) -> str:
        """The greedy what_you_see for ``state`` (its current frame), remembered per prompt."""
        prompt = self.renderer.prompt(state, None, reply=True)
        key = hashlib.blake2b(repr(prompt.key()).encode(), digest_size=16).digest()
        found = self._notes.get(key)
        if found is not None:
            self._notes.move_to_end(key)
            return found
        self.stats.describe_calls += 1
        tokens = self._decode(prompt, self.note_tokens, done=self._closes_note)
        found = note_from(self.tokenizer.decode(tokens, skip_special_tokens=True))
        self._notes[key] = found
        while len(self._notes) > _NOTES_KEPT:
            self._notes.popitem(last=False)
        return found

    def _closes_note(self, tokens: list[int]) -> bool:
        return closing_quote(self.tokenizer.decode(tokens, skip_special_tokens=True)) is not None

    # -- Policy protocol ---------------------------------------------------------------------

    def prior(self, state: State, candidates: Sequence[str]) -> list[float]:
        if len(candidates) == 1:  # the softmax of one score: no model call needed
            self.stats.prior_calls += 1
            return [1.0]
        return softmax(self.scores(state, candidates))

    def act(self, state: State, candidates: Sequence[str]) -> str:
        return greedy(self.prior(state, candidates), candidates)

    def critic(self, state: State) -> float:
        """sigmoid(log P(yes) - log P(no)) of the reply's first token after the critic question."""
        self.stats.critic_calls += 1
        prompt = self.renderer.prompt(state, None, question=self.critic_question)
        _, logits = self._prefill(prompt, checkpoints=(prompt.prefix,))
        return yes_share(logits, self._yes_ids, self._no_ids)

    def scores(self, state: State, candidates: Sequence[str]) -> list[float]:
        return action_scores(self.action_logprobs(state, candidates), self.action_score)

    def action_logprobs(
        self, state: State, candidates: Sequence[str]
    ) -> list[tuple[float, int]]:
        """(summed log-probability, token count) of each candidate's continuation after the
        state's prompt and its note."""
        if not candidates:
            raise ValueError("prior() needs at least one candidate")
        note = self.describe(state)
        self.stats.prior_calls += 1
        prompt = self.renderer.prompt(state, candidates, reply=True, note=note)
        kv, last_logits = self._prefill(prompt, checkpoints=(prompt.prefix,))
        start = next_position(self.model, prompt, self.device)
        continuations = [self.renderer.continuation_ids(c) for c in candidates]

        def score(chunk: list[list[int]]) -> list[float]:
            def rest() -> list[float]:
                self.stats.forwards += 1
                sums, fed = packed_rest(self.model, kv, chunk, share=self.share_prefixes,
                                        start=start, device=self.device)
                self.stats.tokens_scored += fed
                return sums

            return summed_logprobs(last_logits, chunk, rest)

        return logprobs_in_chunks(continuations, self.score_batch, score)

    # -- free replies --------------------------------------------------------------------------

    def respond(self, state: State, candidates: Sequence[str]) -> tuple[Reply, ActionMatch]:
        """The greedy reply to ``state`` with its candidates listed, read leniently and its
        action matched to ``candidates``; where nothing matches, the prior's argmax decides
        (``actions_fallback``). Both outcomes count in ``stats``."""
        self.stats.generate_calls += 1
        text = self._reply(self.renderer.prompt(state, candidates), self.max_new_tokens, None)
        reply, match = read_reply(text, candidates, self.stats)
        if match.how == "fallback":
            match = replace(match, action=self.act(state, candidates))
        return reply, match

    def generate(self, state: State, max_new_tokens: int | None = None) -> str:
        """The action of the greedy reply to ``state`` (no candidate list in the prompt): what
        callers map to a command (``evaluate``'s decode="generate", WebShop's search bar)."""
        self.stats.generate_calls += 1
        limit = self.max_new_tokens if max_new_tokens is None else max_new_tokens
        return self._read(self._reply(self.renderer.prompt(state, None), limit, None))

    def propose(self, state: State) -> list[str]:
        """``text_proposals`` actions: the greedy reply's, then those of replies sampled at
        ``proposal_temperature`` under a seed from the prompt (the same state always gets the
        same proposals)."""
        if self.text_proposals <= 0:
            return []
        found = [self.generate(state)]
        prompt = self.renderer.prompt(state, None)
        seed = int.from_bytes(hashlib.sha256(repr(prompt.key()).encode()).digest()[:8], "little")
        for i in range(self.text_proposals - 1):
            self.stats.generate_calls += 1
            found.append(self._read(self._reply(prompt, self.max_new_tokens, seed + i)))
        return found

    def _read(self, text: str) -> str:
        reply = parse_reply(text)
        count(self.stats, reply)
        return reply.action

    def _reply(self, prompt: MultimodalPrompt, action_tokens: int, seed: int | None) -> str:
        limit = self.note_tokens + action_tokens + _JSON_TOKENS
        tokens = self._decode(prompt, limit, seed=seed)
        return self.tokenizer.decode(tokens, skip_special_tokens=True).strip()

    # -- the model -----------------------------------------------------------------------------

    def _prefill(
        self, prompt: MultimodalPrompt, checkpoints: Iterable[int] = ()
    ) -> tuple[DynamicCache, torch.Tensor]:
        """KV cache and last logits of ``prompt``, prefilling only what the prefix cache does
        not hold; an image is fed whole with its tensors, every token at its own position."""

        def run(start: int, kv: DynamicCache, keep: torch.Tensor) -> torch.Tensor:
            return self.model(
                input_ids=torch.tensor([prompt.ids[start:]], device=self.device),
                position_ids=positions(self.model, prompt, self.device)[..., start:],
                past_key_values=kv,
                use_cache=True,
                logits_to_keep=keep,
                **image_inputs(prompt.images_from(start), self.device),
            ).logits[0].float()

        return prefill(self.cache if self.reuse else None, prompt.key(), run, stats=self.stats,
                       config=self.model.config, device=self.device, checkpoints=checkpoints,
                       snap=prompt.snap)

    def _decode(
        self,
        prompt: MultimodalPrompt,
        limit: int,
        *,
        done: Callable[[list[int]], bool] | None = None,
        seed: int | None = None,
    ) -> list[int]:
        """Tokens written after ``prompt``: greedy, or sampled at ``proposal_temperature``
        under ``seed``; until an end-of-turn token, ``done(tokens)``, or ``limit`` tokens."""
        kv, logits = self._prefill(prompt, checkpoints=(prompt.prefix,))
        kv = fork(kv)  # the cached prompt must not grow
        position = next_position(self.model, prompt, self.device)
        rng = None if seed is None else torch.Generator().manual_seed(seed % 2**63)
        tokens: list[int] = []
        for _ in range(limit):
            if rng is None:
                token = int(logits.argmax())
            else:
                probs = (logits / self.proposal_temperature).softmax(-1).cpu()
                token = int(torch.multinomial(probs, 1, generator=rng))
            if token in self.stop_ids:
                break
            tokens.append(token)
            if done is not None and done(tokens):
                break
            with torch.inference_mode():
                logits = self.model(
                    input_ids=torch.tensor([[token]], device=self.device),
                    position_ids=torch.tensor([[position]], device=self.device),
                    past_key_values=kv,
                    use_cache=True,
                ).logits[0, -1].float()
            position += 1
            self.stats.forwards += 1
        self.stats.tokens_generated += len(tokens)
        return tokens

    def reset_cache(self) -> None:
        """Drop every cached prefix and note (e.g. after the weights changed)."""
        self.cache.clear()
        self._notes.clear()
