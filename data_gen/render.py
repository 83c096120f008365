"""Action images drawn with Pillow: static backgrounds are cached, only the highlights are drawn per image.

Chess: the board (white at the bottom, file and rank labels, no pieces) with the move's from-square
green, its to-square red and an arrow from one to the other; a promotion shows the new piece's letter.
Shell: three shells labelled 1, 2, 3 left to right; the two swapped labels are green; no ball.
"""

from __future__ import annotations

import io
import math
from functools import lru_cache

import chess
from PIL import Image, ImageDraw, ImageFont

from data_gen.shell import SHELLS, parse_swap

DEFAULT_IMAGE_SIZE = 448
LIGHT = (240, 217, 181)
DARK = (181, 136, 99)
FROM_GREEN = (40, 200, 60)
TO_RED = (225, 45, 45)
ARROW = (30, 70, 230)
LABEL = (40, 40, 40)
MARGIN_BG = (255, 255, 255)
SHELL_BODY = (150, 95, 45)
LABEL_BG = (225, 225, 225)
SWAP_GREEN = FROM_GREEN


def _font(px: int) -> ImageFont.FreeTypeFont:
    return ImageFont.load_default(size=max(px, 6))


def board_geometry(size: int) -> tuple[int, int]:
    """(square size, offset of the a8 corner) of a chess image of `size` pixels."""
    square = size // 9
    return square, (size - 8 * square) // 2


def square_box(square: int, size: int = DEFAULT_IMAGE_SIZE) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1), exclusive end, of a python-chess square, white at the bottom."""
    sq, off = board_geometry(size)
    x0 = off + chess.square_file(square) * sq
    y0 = off + (7 - chess.square_rank(square)) * sq
    return x0, y0, x0 + sq, y0 + sq


@lru_cache(maxsize=8)
def _board_background(size: int) -> Image.Image:
    image = Image.new("RGB", (size, size), MARGIN_BG)
    draw = ImageDraw.Draw(image)
    sq, off = board_geometry(size)
    font = _font(int(sq * 0.4))
    for square in chess.SQUARES:
        light = (chess.square_file(square) + chess.square_rank(square)) % 2 == 1
        x0, y0, x1, y1 = square_box(square, size)
        draw.rectangle((x0, y0, x1 - 1, y1 - 1), fill=LIGHT if light else DARK)
    for i in range(8):
        centre = off + i * sq + sq // 2
        draw.text((centre, off + 8 * sq + off // 2), chess.FILE_NAMES[i], fill=LABEL, font=font, anchor="mm")
        draw.text((off // 2, centre), chess.RANK_NAMES[7 - i], fill=LABEL, font=font, anchor="mm")
    return image


def _arrow(draw: ImageDraw.ImageDraw, start: tuple[float, float], end: tuple[float, float], width: float) -> None:
    dx, dy = end[0] - start[0], end[1] - start[1]
    length = math.hypot(dx, dy)
    ux, uy = dx / length, dy / length
    head_len, head_half = width * 3.0, width * 1.8
    base = (end[0] - ux * head_len, end[1] - uy * head_len)
    draw.line((start, base), fill=ARROW, width=max(int(width), 1))
    draw.polygon(
        [end, (base[0] - uy * head_half, base[1] + ux * head_half), (base[0] + uy * head_half, base[1] - ux * head_half)],
        fill=ARROW,
    )


def render_chess_move(uci: str, size: int = DEFAULT_IMAGE_SIZE) -> Image.Image:
    """The move image for a UCI move such as `e2e4` or `e7e8q` (pieces are not drawn)."""
    move = chess.Move.from_uci(uci)
    if move.from_square == move.to_square:
        raise ValueError(f"not a move between two squares: {uci!r}")
    image = _board_background(size).copy()
    draw = ImageDraw.Draw(image)
    boxes = {}
    for square, colour in ((move.from_square, FROM_GREEN), (move.to_square, TO_RED)):
        x0, y0, x1, y1 = boxes[square] = square_box(square, size)
        draw.rectangle((x0, y0, x1 - 1, y1 - 1), fill=colour)
    sq, _ = board_geometry(size)
    centres = [((b[0] + b[2]) / 2, (b[1] + b[3]) / 2) for b in (boxes[move.from_square], boxes[move.to_square])]
    _arrow(draw, centres[0], centres[1], width=max(sq * 0.12, 1.0))
    if move.promotion:
        letter = chess.piece_symbol(move.promotion).upper()
        x0, y0, x1, y1 = boxes[move.to_square]
        draw.text((x0 + sq * 0.06, y0 + sq * 0.02), letter, fill=(255, 255, 255), font=_font(int(sq * 0.45)),
                  anchor="la", stroke_width=1, stroke_fill=(0, 0, 0))
    return image


def shell_label_box(shell: int, size: int = DEFAULT_IMAGE_SIZE) -> tuple[int, int, int, int]:
    """Pixel box (x0, y0, x1, y1), exclusive end, of a shell's number label."""
    slot = size / 3
    half = int(size * 0.09)
    cx, cy = int(slot * (shell - 0.5)), int(size * 0.70)
    return cx - half, cy - half, cx + half, cy + half


@lru_cache(maxsize=8)
def _shell_background(size: int) -> Image.Image:
    image = Image.new("RGB", (size, size), MARGIN_BG)
    draw = ImageDraw.Draw(image)
    slot = size / 3
    for shell in SHELLS:
        cx = slot * (shell - 0.5)
        top, bottom, half_top, half_bottom = size * 0.28, size * 0.55, slot * 0.18, slot * 0.40
        draw.polygon([(cx - half_bottom, bottom), (cx - half_top, top), (cx + half_top, top), (cx + half_bottom, bottom)],
                     fill=SHELL_BODY)
        draw.ellipse((cx - half_top, top - size * 0.05, cx + half_top, top + size * 0.05), fill=SHELL_BODY)
    return image


@lru_cache(maxsize=32)
def _shell_image(action: str, size: int) -> Image.Image:
    swapped = parse_swap(action)
    image = _shell_background(size).copy()
    draw = ImageDraw.Draw(image)
    font = _font(int(size * 0.12))
    for shell in SHELLS:
        x0, y0, x1, y1 = shell_label_box(shell, size)
        draw.rounded_rectangle((x0, y0, x1 - 1, y1 - 1), radius=max((x1 - x0) // 6, 1),
                               fill=SWAP_GREEN if shell in swapped else LABEL_BG)
        draw.text(((x0 + x1) / 2, (y0 + y1) / 2), str(shell), fill=LABEL, font=font, anchor="mm")
    return image


def render_shell_swap(action: str, size: int = DEFAULT_IMAGE_SIZE) -> Image.Image:
    """The swap image for `x swap y`; a fresh copy, so callers may draw on it."""
    return _shell_image(action, size).copy()


def render_action(domain: str, action: str, size: int = DEFAULT_IMAGE_SIZE) -> Image.Image:
    return render_chess_move(action, size) if domain == "chess" else render_shell_swap(action, size)


@lru_cache(maxsize=8192)
def encoded_action(domain: str, action: str, size: int = DEFAULT_IMAGE_SIZE) -> bytes:
    """PNG bytes of `render_action` (cached: encoding costs several times the drawing, and actions repeat)."""
    return encode_png(render_action(domain, action, size))


def encode_png(image: Image.Image) -> bytes:
    """PNG bytes for embedding. The images are flat colours: zlib's run-length strategy is the fastest here
    and gives the smallest files (Z_RLE = 3)."""
    buffer = io.BytesIO()
    image.save(buffer, format="PNG", compress_level=1, compress_type=3)
    return buffer.getvalue()
