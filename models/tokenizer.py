"""Small byte-level BPE tokenizers trained locally for the tiny models.

Digits are always single tokens, and runs of chess piece letters are never merged, so a FEN placement such as
`rnbqkbnr/pppp1ppp/8` is spelled one square at a time: a model with a few layers can then learn board updates.
"""

from __future__ import annotations

import json
from collections.abc import Iterable

from tokenizers import AddedToken, Tokenizer, decoders, models, pre_tokenizers, trainers
from transformers import PreTrainedTokenizerFast

PIECE_LETTERS = frozenset("pnbrqkPNBRQK")
SPACE_MARK = "\u0120"  # how byte-level BPE writes a leading space


def _is_piece_run(token: str) -> bool:
    return bool(token) and set(token) <= PIECE_LETTERS


def _keeps_pieces_apart(left: str, right: str) -> bool:
    return not (_is_piece_run(left.removeprefix(SPACE_MARK)) and _is_piece_run(right))


def _without_piece_merges(tokenizer: Tokenizer, num_special: int) -> Tokenizer:
    spec = json.loads(tokenizer.to_str())
    model = spec["model"]
    merges = [tuple(m.split(" ", 1)) if isinstance(m, str) else tuple(m) for m in model["merges"]]
    by_id = sorted(model["vocab"].items(), key=lambda item: item[1])
    tokens = [token for token, _ in by_id[: num_special + len(pre_tokenizers.ByteLevel.alphabet())]]
    known, kept = set(tokens), []
    for left, right in merges:  # in training order, so a merge's parts are known before it is met
        if left in known and right in known and _keeps_pieces_apart(left, right) and left + right not in known:
            kept.append((left, right))
            known.add(left + right)
            tokens.append(left + right)
    model["vocab"] = {token: index for index, token in enumerate(tokens)}
    model["merges"] = [[a, b] for a, b in kept]
    return Tokenizer.from_str(json.dumps(spec))


def train_tokenizer(lines: Iterable[str], special_tokens: list[str], vocab_size: int = 1024) -> Tokenizer:
    """Byte-level BPE over `lines`; `special_tokens` take the first ids, in the order given."""
    tokenizer = Tokenizer(models.BPE())
    tokenizer.pre_tokenizer = pre_tokenizers.Sequence(
        [pre_tokenizers.Digits(individual_digits=True), pre_tokenizers.ByteLevel(add_prefix_space=False)]
    )
    tokenizer.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size,
        special_tokens=special_tokens,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tokenizer.train_from_iterator(lines, trainer=trainer)
    return _without_piece_merges(tokenizer, num_special=len(special_tokens))


def wrap_tokenizer(
    tokenizer: Tokenizer, named_tokens: dict[str, str], chat_template: str, phrases: Iterable[str] = ()
) -> PreTrainedTokenizerFast:
    """A transformers tokenizer; `named_tokens` maps attribute names (`eos_token`, `image_token`, ...) to tokens.

    Each of `phrases` becomes one ordinary (non-special) token, matched before BPE and kept when decoding.
    """
    wrapped = PreTrainedTokenizerFast(
        tokenizer_object=tokenizer,
        chat_template=chat_template,
        clean_up_tokenization_spaces=False,
        **named_tokens,
    )
    wrapped.add_tokens([AddedToken(p, normalized=False, special=False) for p in phrases])
    return wrapped
