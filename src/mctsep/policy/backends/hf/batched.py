"""Many prompts in one forward: the priors (or critic answers) of several states at once.

``search.lockstep`` gathers the questions of K trees; this answers them in one forward. Each
prompt keeps what the prefix cache already holds for it: the cached K/V of every prompt are
left-padded to a common length and batched, and each row feeds only its uncached tokens followed
by its candidates' token trie (``candidate_trie``). A 4D mask lets each row's tokens see its own
cached prefix, its own earlier new tokens (causal) and, for a trie token, its ancestors in the
trie; positions are those each token has in its own prompt. So every score is the score of the
one-prompt path (``HFPolicy.action_logprobs``) up to float32 rounding, and the new K/V of every
prompt are cached as the one-prompt path would cache them.

The LM head runs only at the positions read (last new token, checkpoints, trie nodes): full
logits of K rows of a few hundred tokens over a 49k vocabulary would take hundreds of MB.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import torch
from transformers import DynamicCache

from mctsep.policy.backends.hf.cache import fork


@dataclass
class Trie:
    """Candidates' continuations (minus each one's last token) as a token trie.

    ``inputs[k]`` is fed at trie node k, at ``depth[k]`` after the prompt; ``parent[k]`` is -1 at
    the root level; ``reads`` are (candidate, node, target): the logits at ``node`` score
    ``target``, the candidate's next token. With ``share`` off each candidate has its own path.
    """

    inputs: list[int] = field(default_factory=list)
    parent: list[int] = field(default_factory=list)
    depth: list[int] = field(default_factory=list)
    reads: list[tuple[int, int, int]] = field(default_factory=list)

    def ancestry(self) -> torch.Tensor:
        """[nodes, nodes] bool: node k sees node j iff j is k or one of its ancestors."""
        total = len(self.inputs)
        seen = torch.zeros((total, total), dtype=torch.bool)
        for node, up in enumerate(self.parent):
            if up >= 0:
                seen[node] = seen[up]
            seen[node, node] = True
        return seen


def candidate_trie(continuations: Sequence[Sequence[int]], share: bool = True) -> Trie:
    trie = Trie()
    node_of: dict[tuple[int, ...], int] = {}
    for i, c in enumerate(continuations):
        for j in range(len(c) - 1):
            key = tuple(c[: j + 1]) if share else (i, *c[: j + 1])
            node = node_of.get(key)
            if node is None:
                node = node_of[key] = len(trie.inputs)
                trie.parent.append(trie.reads[-1][1] if j else -1)
                trie.depth.append(j)
                trie.inputs.append(c[j])
            trie.reads.append((i, node, c[j + 1]))
    return trie


def trie_rest(node_logits: torch.Tensor, trie: Trie, count: int) -> list[float]:
    """Each of ``count`` continuations' summed log-probability after its first token, read off
    the trie nodes' logits ([nodes, vocab])."""
    sums = torch.zeros(count, dtype=torch.float32)
    if trie.reads:
        owner, node, target = (torch.tensor(col) for col in zip(*trie.reads, strict=True))
        logits = node_logits.float()
        picked = logits[node, target] - logits.logsumexp(-1)[node]
        sums.index_add_(0, owner, picked.cpu())
    return sums.tolist()


def trie_sums(
    first_logits: torch.Tensor, node_logits: torch.Tensor, trie: Trie,
    continuations: Sequence[Sequence[int]],
) -> list[float]:
    """Summed log-probabilities of each continuation: its first token from the prompt's last
    logits, the rest from the trie (``trie_rest``)."""
    first = first_logits.float().log_softmax(-1)
    rest = trie_rest(node_logits, trie, len(continuations))
    return [float(first[c[0]]) + r for c, r in zip(continuations, rest, strict=True)]


@dataclass
class Prompt:
    """One row of a batched forward: a prompt, what the cache gives of it, and its trie."""

    ids: list[int]
    checkpoints: tuple[int, ...] = ()
    trie: Trie = field(default_factory=Trie)
    start: int = 0  # tokens the cached ``kv`` covers
    kv: DynamicCache | None = None
    exact: torch.Tensor | None = None  # last logits when the whole prompt is cached


@dataclass
class RowOut:
    last_logits: torch.Tensor  # after the prompt's last token
    node_logits: torch.Tensor  # [trie nodes, vocab]


def forward_many(policy, prompts: list[Prompt]) -> list[RowOut]:
    """One forward over ``prompts`` (``policy`` an HFPolicy): their last logits and trie-node
    logits; each prompt's K/V (and checkpoints) are put into ``policy.cache``."""
    model, device, stats = policy.model, policy.device, policy.stats
    for p in prompts:
        _lookup(policy, p)
    news = [p.ids[p.start:] if p.exact is None else [] for p in prompts]
    lengths = [len(n) + len(p.trie.inputs) for n, p in zip(news, prompts, strict=True)]
    batch, width = len(prompts), max(max(lengths), 1)
    past = max(p.start for p in prompts)
    inputs = torch.full((batch, width), policy.pad_id, dtype=torch.long)
    positions = torch.zeros((batch, width), dtype=torch.long)
    allowed = torch.zeros((batch, width, past + width), dtype=torch.bool)
    for i, (p, new) in enumerate(zip(prompts, news, strict=True)):
        n, t = len(new), len(p.trie.inputs)
        allowed[i, :, past - p.start : past] = True  # the row's own cached prefix
        inputs[i, :n] = torch.tensor(new, dtype=torch.long)
        positions[i, :n] = torch.arange(p.start, p.start + n)
        allowed[i, :n, past : past + n] = torch.ones((n, n), dtype=torch.bool).tril()
        if t:
            inputs[i, n : n + t] = torch.tensor(p.trie.inputs, dtype=torch.long)
            positions[i, n : n + t] = len(p.ids) + torch.tensor(p.trie.depth)
            allowed[i, n : n + t, past : past + n] = True
            allowed[i, n : n + t, past + n : past + n + t] = p.trie.ancestry()
        for q in range(n + t, width):  # padding sees only itself (no empty softmax row)
            allowed[i, q, :] = False
            allowed[i, q, past + q] = True
    dtype = model.dtype
    mask = torch.zeros((batch, 1, width, past + width), dtype=dtype)
    mask.masked_fill_(~allowed.unsqueeze(1), torch.finfo(dtype).min)
    cache = _padded_cache(policy, prompts, past)
    with torch.inference_mode():
        hidden = model.get_decoder()(
            input_ids=inputs.to(device),
            attention_mask=mask.to(device),
            position_ids=positions.to(device),
            past_key_values=cache,
            use_cache=True,
        ).last_hidden_state
        rows, cols, spans = [], [], []
        for i, (p, new) in enumerate(zip(prompts, news, strict=True)):
            n, t = len(new), len(p.trie.inputs)
            marks = sorted({c for c in p.checkpoints if p.start < c < len(p.ids)}) if n else []
            at = [m - 1 - p.start for m in marks] + ([n - 1] if n else []) + list(range(n, n + t))
            spans.append((len(rows), marks))
            rows += [i] * len(at)
            cols += at
        head = model.get_output_embeddings()
        logits = head(hidden[torch.tensor(rows, device=device),
                             torch.tensor(cols, device=device)]).float()
    stats.forwards += 1
    out = []
    for i, (p, new) in enumerate(zip(prompts, news, strict=True)):
        n, t = len(new), len(p.trie.inputs)
        begin, marks = spans[i]
        stats.tokens_prefilled += n
        stats.tokens_reused += len(p.ids) - n
        stats.tokens_scored += t
        if n:
            last = logits[begin + len(marks)]
            _store(policy, p, cache, i, past, n, marks, logits[begin : begin + len(marks)], last)
        else:
            last = p.exact
        nodes_at = begin + len(marks) + (1 if n else 0)
        out.append(RowOut(last, logits[nodes_at : nodes_at + t]))
    return out


def _lookup(policy, p: Prompt) -> None:
    """What the prefix cache holds of ``p`` (as ``HFPolicy._prefill`` looks it up)."""
    n = len(p.ids)
    match = policy.cache.lookup(p.ids) if policy.reuse else None
    if match is not None and match.entry is not None and match.length == n == len(match.entry):
        policy.stats.cache_hits += 1
        p.start, p.kv, p.exact = n, match.entry.kv, match.entry.last_logits
        return
    if match is not None and match.entry is not None and match.length > 0:
        p.start = min(match.length, n - 1)  # at least one new token yields the last logits
        p.kv = fork(match.entry.kv)
        p.kv.crop(p.start - len(match.entry))
        policy.stats.cache_hits += 1
    else:
        policy.stats.cache_misses += 1


def _padded_cache(policy, prompts: list[Prompt], past: int) -> DynamicCache:
    """The prompts' cached K/V, left-padded with zeros to ``past`` (the mask hides the pads)."""
    cache = DynamicCache(config=policy.model.config)
    if past == 0:
        return cache
    template = next(p.kv for p in prompts if p.kv is not None and p.start == past)
    for index, layer in enumerate(template.layers):
        shape = list(layer.keys.shape)
        shape[0], shape[2] = len(prompts), past
        keys = layer.keys.new_zeros(shape)
        values = layer.values.new_zeros(shape[:3] + [layer.values.shape[3]])
        for i, p in enumerate(prompts):
            if p.kv is not None and p.start:
                keys[i, :, past - p.start :] = p.kv.layers[index].keys[0, :, : p.start]
                values[i, :, past - p.start :] = p.kv.layers[index].values[0, :, : p.start]
        cache.update(keys, values, index)
    return cache


def _store(policy, p: Prompt, cache: DynamicCache, row: int, past: int, n: int,
           marks: list[int], mark_logits: torch.Tensor, last: torch.Tensor) -> None:
    """Cache ``p``'s whole prompt and its checkpoints, as one batch-1 K/V each."""
    if not policy.reuse:
        return
    whole = DynamicCache(config=policy.model.config)
    for index, layer in enumerate(cache.layers):
        # new tensors (cat / clone), not views of the batch's: the cache must not pin it
        keys = layer.keys[row : row + 1, :, past : past + n]
        values = layer.values[row : row + 1, :, past : past + n]
        if p.kv is not None and p.start:
            keys = torch.cat([p.kv.layers[index].keys[:, :, : p.start], keys], dim=2)
            values = torch.cat([p.kv.layers[index].values[:, :, : p.start], values], dim=2)
        else:
            keys, values = keys.clone(), values.clone()
        whole.update(keys, values, index)
    for mark, logits in zip(marks, mark_logits, strict=True):
        view = fork(whole)
        view.crop(mark - len(p.ids))
        policy.cache.put(p.ids[:mark], view, logits)
    policy.cache.put(p.ids, whole, last)
