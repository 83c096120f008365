import chess
import pytest

from models.corpus import build_corpus
from models.tokenizer import train_tokenizer

SPECIALS = ["<pad>", "<eos>", "<start_of_image>"]
LINES = [
    "Start: ball under shell 2",
    "Move 3: ball under shell 1",
    "Move 3: 1 swap 3, ball under shell 1",
    "BOARD_AFTER_MOVE_4: rnbqkbnr/pppp1ppp/8/4p3/4P3/8/PPPP1PPP/RNBQKBNR",
    "MOVE_4: e2e4, BOARD_AFTER_MOVE_4: rnbqkbnr/pppp1ppp/8/4p3/4P3/8/PPPP1PPP/RNBQKBNR",
    "FINAL ANSWER: 3",
    "FINAL ANSWER: " + chess.STARTING_FEN,
]


@pytest.fixture(scope="module")
def tokenizer():
    return train_tokenizer(build_corpus(seed=1, games=20, shell_rounds=20), SPECIALS)


def test_special_tokens_take_the_first_ids_and_stay_whole(tokenizer):
    assert [tokenizer.token_to_id(t) for t in SPECIALS] == [0, 1, 2]
    assert tokenizer.encode("swap<start_of_image>swap").ids.count(2) == 1


@pytest.mark.parametrize("line", LINES)
def test_lines_round_trip(tokenizer, line):
    assert tokenizer.decode(tokenizer.encode(line).ids) == line


def test_digits_and_board_squares_are_single_tokens(tokenizer):
    placement = "rnbqkbnr/pppp1ppp/8/4p3/4P3/8/PPPP1PPP/RNBQKBNR"
    tokens = [t.removeprefix("\u0120") for t in tokenizer.encode(" " + placement).tokens]
    assert "".join(tokens) == placement
    assert all(len(t) == 1 for t in tokens)
    assert all(len(t.removeprefix("\u0120")) == 1 for t in tokenizer.encode("1 swap 3 e2e4 1234").tokens if t[-1].isdigit())


def test_vocabulary_is_small_but_merges_common_words(tokenizer):
    assert 400 < tokenizer.get_vocab_size() <= 1024
    assert "\u0120swap" in tokenizer.get_vocab() and "\u0120shell" in tokenizer.get_vocab()


def test_benchmark_phrases_are_single_tokens_and_decode_verbatim(tokenizer):
    from models.corpus import PHRASES, SHELL_INSTRUCTION
    from models.tokenizer import wrap_tokenizer

    wrapped = wrap_tokenizer(tokenizer, {"pad_token": "<pad>", "eos_token": "<eos>"}, "", PHRASES)
    text = f"{SHELL_INSTRUCTION}\n\nThe initial state is: 2\nHere are the moves played:\n1 swap 3\n"
    ids = wrapped(text, add_special_tokens=False)["input_ids"]
    assert ids[0] == wrapped.convert_tokens_to_ids(SHELL_INSTRUCTION)
    assert wrapped.decode(ids) == text
    trace = "Start: ball under shell 2\nMove 1: 1 swap 3, ball under shell 2\nFINAL ANSWER: 2"
    trace_ids = wrapped(trace, add_special_tokens=False)["input_ids"]
    assert wrapped.decode(trace_ids) == trace
    assert len(trace_ids) < len(tokenizer.encode(trace).ids) * 0.6
    for line in LINES:
        assert wrapped.decode(wrapped(line, add_special_tokens=False)["input_ids"]) == line


@pytest.mark.parametrize("domain,style", [("chess", "zero-shot"), ("chess", "chain-of-thought"),
                                          ("chess", "fen-trace"), ("shell", "zero-shot"), ("shell", "chain-of-thought")])
def test_benchmark_prompt_with_its_blank_line_is_phrase_tokens_and_decodes_verbatim(tokenizer, domain, style):
    from data_gen.prompts import FINAL_QUESTIONS, INSTRUCTIONS, build_prompt
    from models.corpus import PHRASES
    from models.tokenizer import wrap_tokenizer

    wrapped = wrap_tokenizer(tokenizer, {"pad_token": "<pad>", "eos_token": "<eos>"}, "", PHRASES)
    board = chess.Board()
    row = ({"example_id": "c", "initial_state": board.fen(), "actions": ["e2e4", "e7e5"]} if domain == "chess"
           else {"example_id": "s", "initial_state": 2, "actions": ["1 swap 3", "2 swap 3"]})
    text = build_prompt(row, domain, style=style)["prompt"][0]["content"][0]["text"]
    ids = wrapped(text, add_special_tokens=False)["input_ids"]
    instruction, question = (wrapped.convert_tokens_to_ids(p) for p in (INSTRUCTIONS[domain],
                                                                       FINAL_QUESTIONS[(domain, style)]))
    assert ids[0] == instruction and ids.count(question) == 2
    assert wrapped.decode(ids[1:ids.index(question)]) == "\n\n"  # the blank line costs at most two tokens
    assert ids.index(question) <= 3
    assert wrapped.decode(ids) == text


@pytest.mark.parametrize("domain", ["chess", "shell"])
def test_perception_prompt_parts_are_single_phrase_tokens(tokenizer, domain):
    from PIL import Image

    from data_gen.prompts import build_perception_prompt
    from models.corpus import PHRASES
    from models.tokenizer import wrap_tokenizer

    wrapped = wrap_tokenizer(tokenizer, {"pad_token": "<pad>", "eos_token": "<eos>"}, "", PHRASES)
    prompt = build_perception_prompt(domain, Image.new("RGB", (8, 8)))
    texts = [part["text"] for part in prompt["prompt"][0]["content"] if part["type"] == "text"]
    assert len(texts) == 2
    for text in texts:
        ids = wrapped(text, add_special_tokens=False)["input_ids"]
        assert wrapped.convert_tokens_to_ids(text.strip()) in ids
        assert len(ids) <= 2 and wrapped.decode(ids) == text


def test_every_prompt_phrase_occurs_in_a_benchmark_prompt():
    from data_gen.prompts import FINAL_QUESTIONS, IMAGE_CAPTIONS, INSTRUCTIONS, PERCEPTION_TEXTS
    from models.corpus import PHRASES, PROMPT_LINES, _phrases

    prompt_texts = [*INSTRUCTIONS.values(), *FINAL_QUESTIONS.values(), *IMAGE_CAPTIONS.values(),
                    *(part for parts in PERCEPTION_TEXTS.values() for part in parts),
                    "The initial state is: 2\nHere are the moves played:\n"]
    from_prompts = [phrase for line in PROMPT_LINES for phrase in _phrases(line)]
    assert set(from_prompts) <= set(PHRASES)
    missing = [p for p in from_prompts if p != "You are a helpful assistant." and not any(p in t for t in prompt_texts)]
    assert missing == []
