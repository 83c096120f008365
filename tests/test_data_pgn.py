import bz2
import gzip

import chess
import pytest
import zstandard

from data_gen.errors import DataGenError
from data_gen.generate import generate_dataset
from data_gen.loader import load_split
from data_gen.pgn_source import PgnCounts, iter_games

GOOD = [
    "1. e4 e5 2. Nf3 Nc6 3. Bb5 a6 4. Ba4 Nf6 5. O-O Be7 6. Re1 b5 7. Bb3 d6 1/2-1/2",
    "1. d4 d5 2. c4 e6 3. Nc3 Nf6 4. Bg5 Be7 5. e3 O-O 6. Nf3 h6 7. Bh4 b6 1-0",
    "1. c4 e5 2. Nc3 Nf6 3. Nf3 Nc6 4. g3 d5 5. cxd5 Nxd5 6. Bg2 Nb6 7. O-O Be7 0-1",
    "1. e4 c5 2. Nf3 d6 3. d4 cxd4 4. Nxd4 Nf6 5. Nc3 a6 6. Be3 e5 7. Nb3 Be6 *",
]
ILLEGAL = "1. e4 e5 2. Ke3 Nc6 3. Bb5 a6 4. Ba4 Nf6 5. O-O Be7 6. Re1 b5 *"
SHORT = "1. e4 e5 2. Nf3 *"


def _pgn_text(movetexts):
    games = []
    for i, text in enumerate(movetexts):
        games.append(f'[Event "test {i}"]\n[White "a"]\n[Black "b"]\n[Result "*"]\n\n{text}\n')
    return "\n".join(games)


TEXT = _pgn_text([GOOD[0], ILLEGAL, GOOD[1], SHORT, GOOD[2], GOOD[3]])


@pytest.fixture(params=[".pgn", ".pgn.bz2", ".pgn.gz", ".pgn.zst"])
def pgn_file(request, tmp_path):
    path = tmp_path / f"games{request.param}"
    data = TEXT.encode()
    if request.param.endswith("bz2"):
        data = bz2.compress(data)
    elif request.param.endswith("gz"):
        data = gzip.compress(data)
    elif request.param.endswith("zst"):
        data = zstandard.ZstdCompressor().compress(data)
    path.write_bytes(data)
    return path


def test_streams_games_and_counts_the_skipped_ones(pgn_file):
    counts = PgnCounts()
    games = list(iter_games(str(pgn_file), min_plies=10, counts=counts))
    assert len(games) == 4 and (counts.read, counts.malformed, counts.too_short) == (6, 1, 1)
    board, moves = games[0]
    assert board.fen() == chess.STARTING_FEN and moves[0].uci() == "e2e4"


def test_generates_from_pgn_with_the_games_in_order(pgn_file, tmp_path):
    summary = generate_dataset("chess", tmp_path / "c", train=2, validation=1, test=1, num_actions=10,
                               pgn=str(pgn_file), num_proc=1)
    assert summary["pgn_games"] == {"read": 6, "malformed": 1, "too_short": 1}
    train = load_split("chess", str(tmp_path / "c"), split="train", images=False)
    assert train[0]["actions"][:4] == ["e2e4", "e7e5", "g1f3", "b8c6"]
    assert train[1]["actions"][:2] == ["d2d4", "d7d5"]


def test_random_start_ply_from_pgn(tmp_path):
    path = tmp_path / "g.pgn"
    path.write_text(TEXT)
    generate_dataset("chess", tmp_path / "c", train=4, validation=0, test=0, num_actions=3, pgn=str(path),
                     start_ply="random", seed=3, num_proc=1)
    rows = list(load_split("chess", str(tmp_path / "c"), split="train", images=False))
    assert any(r["initial_state"] != chess.STARTING_FEN for r in rows)
    for r in rows:
        board = chess.Board(r["initial_state"])
        for uci in r["actions"]:
            board.push_uci(uci)
        assert board.fen() == r["final_state"]


def test_too_few_usable_games_is_an_error_and_writes_nothing(tmp_path):
    path = tmp_path / "g.pgn.gz"
    path.write_bytes(gzip.compress(TEXT.encode()))
    with pytest.raises(DataGenError, match="only 4 usable games"):
        generate_dataset("chess", tmp_path / "c", train=4, validation=1, test=0, num_actions=10, pgn=str(path))
    assert not (tmp_path / "c").exists()
