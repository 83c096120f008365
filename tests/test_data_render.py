import chess
import pytest

from data_gen import render
from data_gen.render import render_chess_move, render_shell_swap, shell_label_box, square_box


def _counts(image, box):
    crop = image.crop(box)
    return crop.getcolors(crop.width * crop.height)  # never more colours than pixels


def _colours(image, box):
    return {colour for _, colour in _counts(image, box)}


def _dominant(image, box):
    return max(_counts(image, box))[1]


@pytest.mark.parametrize("uci", ["e2e4", "g1f3", "a7a8q", "h8a1", "b1c3", "e1g1"])
def test_chess_from_square_is_green_and_to_square_red(uci):
    move = chess.Move.from_uci(uci)
    image = render_chess_move(uci, size=224)
    assert image.size == (224, 224) and image.mode == "RGB"
    for square in chess.SQUARES:
        colour = _dominant(image, square_box(square, 224))
        if square == move.from_square:
            assert colour == render.FROM_GREEN
        elif square == move.to_square:
            assert colour == render.TO_RED
        else:
            light = (chess.square_file(square) + chess.square_rank(square)) % 2 == 1
            assert colour == (render.LIGHT if light else render.DARK)


def test_white_is_at_the_bottom_and_arrow_joins_the_squares():
    image = render_chess_move("a1h8", size=448)
    a1, h8 = square_box(chess.A1, 448), square_box(chess.H8, 448)
    assert a1[1] > h8[1] and a1[0] < h8[0]  # a1 bottom left
    middle = square_box(chess.D4, 448)
    assert render.ARROW in _colours(image, middle)  # the arrow passes over d4 on the diagonal
    plain = render_chess_move("a1a2", size=448)
    assert render.ARROW not in _colours(plain, middle)


def test_promotion_draws_a_letter_but_plain_move_does_not():
    box = square_box(chess.E8, 448)
    promo = _colours(render_chess_move("e7e8q", 448), box)
    plain = _colours(render_chess_move("e7e8", 448), box)
    assert (255, 255, 255) in promo and (255, 255, 255) not in plain


@pytest.mark.parametrize("action", ["1 swap 2", "1 swap 3", "2 swap 3"])
def test_shell_green_labels_are_the_swapped_shells(action):
    image = render_shell_swap(action, size=448)
    swapped = {int(action[0]), int(action[-1])}
    for shell in (1, 2, 3):
        colour = _dominant(image, shell_label_box(shell, 448))
        assert (colour == render.SWAP_GREEN) == (shell in swapped)
    boxes = [shell_label_box(s, 448) for s in (1, 2, 3)]
    assert boxes[0][0] < boxes[1][0] < boxes[2][0]  # 1, 2, 3 left to right


def test_renders_are_fresh_copies_and_bad_actions_fail():
    a = render_shell_swap("1 swap 2")
    a.putpixel((0, 0), (1, 2, 3))
    assert render_shell_swap("1 swap 2").getpixel((0, 0)) != (1, 2, 3)
    with pytest.raises(ValueError):
        render_shell_swap("2 swap 1")
    with pytest.raises(ValueError):
        render_chess_move("e2e2")
