import json

import pytest

from rewards.invalid_boards import CAUSES, invalid_cause, invalid_causes, rank_width
from rewards.scoring import score_chess

START = "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1"
TARGET = "rnbqkbnr/pppp1ppp/4p3/8/8/3P1N2/PPP1PPPP/RNBQKB1R b KQkq - 0 2"
STEPS = ("g1f3 N: 1 RNBQKBNR -> RNBQKB1R, 3 8 -> 5N2\n"
         "e7e6 p: 7 pppppppp -> pppp1ppp, 6 8 -> 4p3\n"
         "d2d3 P: 2 PPPPPPPP -> PPP1PPPP, 3 5N2 -> {rank3}\n")


def answer(rank3: str, final: str) -> str:
    return STEPS.format(rank3=rank3) + f"FINAL ANSWER: {final}"


@pytest.mark.parametrize("response, cause", [
    # the step splits `5N2` wrong: 3PN2 covers 7 squares
    (answer("3PN2", "rnbqkbnr/pppp1ppp/4p3/8/8/3PN2/PPP1PPPP/RNBQKB1R b KQkq - 0 2"), "step"),
    # every step right, the final FEN has a rank of 9 squares
    (answer("3P1N2", "rnbqkbnr/pppp1ppp/4p3/8/8/3P1N3/PPP1PPPP/RNBQKB1R b KQkq - 0 2"), "final"),
    # every step right, the final FEN has nine ranks
    (answer("3P1N2", "rnbqkbnr/pppp1ppp/4p3/8/8/8/3P1N2/PPP1PPPP/RNBQKB1R b KQkq - 0 2"), "final"),
    (answer("3P1N2", "I cannot tell"), "no_answer"),
    (STEPS.format(rank3="3P1N2"), "no_answer"),
    # 8 x 8 squares, but the side to move is not w or b
    (answer("3P1N2", "rnbqkbnr/pppp1ppp/4p3/8/8/3P1N2/PPP1PPPP/RNBQKB1R x KQkq - 0 2"), "other"),
])
def test_each_rejected_answer_gets_the_cause_the_evaluator_would_see(response, cause):
    assert not score_chess(response, TARGET, START)["valid"]
    assert invalid_cause(response) == cause


def test_the_counts_cover_only_the_answers_the_evaluator_rejected():
    right = answer("3P1N2", TARGET)
    assert score_chess(right, TARGET, START)["valid"]
    wrong_step = answer("3PN2", "rnbqkbnr/pppp1ppp/4p3/8/8/3PN2/PPP1PPPP/RNBQKB1R b KQkq - 0 2")
    records = [{"response": r, "scores": score_chess(r, TARGET, START)} for r in (right, wrong_step, wrong_step, "")]
    assert invalid_causes(records) == {"invalid": 3, "step": 2, "final": 0, "no_answer": 1, "other": 0}
    assert invalid_causes([]) == {"invalid": 0, **dict.fromkeys(CAUSES, 0)}


def test_rank_width_counts_digits_by_value_and_pieces_as_one():
    assert [rank_width(r) for r in ("8", "3P1N2", "3PN2", "rnbqkbnr", "")] == [8, 8, 7, 8, 0]


def test_the_chess_report_says_why_boards_were_rejected(tmp_path):
    from pipeline.report import invalid_boards, invalid_boards_line
    from pipeline.stages import Paths

    paths = Paths(tmp_path / "run")
    step = answer("3PN2", "rnbqkbnr/pppp1ppp/4p3/8/8/3PN2/PPP1PPPP/RNBQKB1R b KQkq - 0 2")
    final = answer("3P1N2", "rnbqkbnr/pppp1ppp/4p3/8/8/3P1N3/PPP1PPPP/RNBQKB1R b KQkq - 0 2")
    responses = {"base": ["", ""], "sft": [step, final], "grpo": [answer("3P1N2", TARGET), final]}
    for stage, answers in responses.items():
        folder = paths.eval_dir(stage) / "responses"
        folder.mkdir(parents=True)
        for modality in ("text", "image"):
            lines = [json.dumps({"index": i, "example_id": f"ex{i}", "target": TARGET, "initial_state": START,
                                 "actions": ["g1f3", "e7e6", "d2d3"], "response": r if modality == "text" else "",
                                 "scores": score_chess(r if modality == "text" else "", TARGET, START)})
                     for i, r in enumerate(answers)]
            (folder / f"chess-{modality}.jsonl").write_text("\n".join(lines) + "\n")
    causes = invalid_boards(paths, ["text", "image"])
    assert causes["text"]["sft"] == {"invalid": 2, "step": 1, "final": 1, "no_answer": 0, "other": 0}
    assert causes["text"]["grpo"]["invalid"] == 1 and causes["image"]["grpo"]["no_answer"] == 2
    line = invalid_boards_line(causes, "text")
    assert "warm-up 2 (1 in a step, 1 in the final FEN, 0 with no final FEN, 0 other)" in line
    assert "GRPO 1 (0 in a step, 1 in the final FEN" in line and "base" not in line
    clean = {"text": {stage: {"invalid": 0, **dict.fromkeys(CAUSES, 0)} for stage in responses}}
    assert invalid_boards_line(clean, "text") is None
