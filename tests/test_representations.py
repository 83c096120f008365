"""inference.representations: linear CKA against its definition, the probes, the action span, and the whole
analysis on a tiny model."""

import numpy as np
import pytest

from inference import representations as rep


def _reference_cka(x, y):
    """CKA straight from the HSIC formula with centring matrices: HSIC(K, L) = tr(K H L H) / (n - 1)^2."""
    n = len(x)
    h = np.eye(n) - np.ones((n, n)) / n
    k, l_ = x @ x.T, y @ y.T

    def hsic(a, b):
        return np.trace(a @ h @ b @ h) / (n - 1) ** 2

    return hsic(k, l_) / np.sqrt(hsic(k, k) * hsic(l_, l_))


def _rotation(dim, rng):
    q, r = np.linalg.qr(rng.normal(size=(dim, dim)))
    return q * np.sign(np.diag(r))


def test_cka_is_one_for_identical_inputs():
    x = np.random.default_rng(0).normal(size=(50, 8))
    assert rep.linear_cka(x, x) == pytest.approx(1.0, abs=1e-12)
    wide = np.random.default_rng(1).normal(size=(10, 40))  # fewer rows than columns: the Gram path
    assert rep.linear_cka(wide, wide) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize("shape", [(60, 6), (12, 30)])
def test_cka_is_invariant_to_rotation_and_isotropic_scaling(shape):
    rng = np.random.default_rng(2)
    x = rng.normal(size=shape)
    y = x @ rng.normal(size=(shape[1], shape[1])) + 0.5 * rng.normal(size=shape)
    base = rep.linear_cka(x, y)
    assert 0.05 < base < 0.99
    assert rep.linear_cka(x @ _rotation(shape[1], rng), y) == pytest.approx(base, rel=1e-9)
    assert rep.linear_cka(x, 7.5 * y @ _rotation(shape[1], rng)) == pytest.approx(base, rel=1e-9)
    assert rep.linear_cka(0.01 * x, y + 3.0) == pytest.approx(base, rel=1e-9)  # scale and a constant shift


def test_cka_is_near_zero_for_independent_data_with_many_more_rows_than_columns():
    rng = np.random.default_rng(3)
    x, y = rng.normal(size=(5000, 5)), rng.normal(size=(5000, 5))
    assert rep.linear_cka(x, y) < 0.01
    # ... but not with few rows: the chance level that cka_shuffled reports is what CKA is compared against
    few = rep.linear_cka(rng.normal(size=(20, 5)), rng.normal(size=(20, 5)))
    assert few > rep.linear_cka(x, y)


@pytest.mark.parametrize("shape", [(40, 7), (9, 25)])
def test_cka_equals_the_hsic_reference_on_random_data(shape):
    rng = np.random.default_rng(4)
    for _ in range(5):
        x, y = rng.normal(size=shape), rng.normal(size=(shape[0], shape[1] + 3)) ** 3
        assert rep.linear_cka(x, y) == pytest.approx(_reference_cka(x, y), rel=1e-9)


def test_cka_bad_input():
    with pytest.raises(ValueError, match="paired rows"):
        rep.linear_cka(np.zeros((5, 2)), np.zeros((6, 2)))
    with pytest.raises(ValueError, match="2-D"):
        rep.linear_cka(np.zeros(5), np.zeros(5))
    assert rep.linear_cka(np.ones((5, 3)), np.random.default_rng(0).normal(size=(5, 3))) == 0.0


def test_shuffled_cka_is_the_chance_level_of_a_paired_match():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(300, 10))
    assert rep.linear_cka(x, x) == pytest.approx(1.0)
    assert rep.shuffled_cka(x, x, seed=0) < 0.1
    assert rep.shuffled_cka(x, x, seed=0) == rep.shuffled_cka(x, x, seed=0)  # seeded


def test_mean_cosine():
    x = np.random.default_rng(6).normal(size=(20, 4)) + 3.0
    assert rep.mean_cosine(x, x) == pytest.approx(1.0)
    assert rep.mean_cosine(x, -x) == pytest.approx(-1.0)
    assert rep.mean_cosine(x, 2 * x + 0.0) == pytest.approx(1.0)


def _separable(n, rng, classes=3, dim=12):
    labels = rng.integers(0, classes, size=n)
    centres = rng.normal(size=(classes, dim)) * 4
    return centres[labels] + rng.normal(size=(n, dim)), labels


def test_probe_transfers_between_identical_codes_and_not_to_noise():
    rng = np.random.default_rng(7)
    x, labels = _separable(120, rng)
    state = rep.StateLabels(labels[:, None], np.ones((120, 1), bool), 3, "test")
    same = rep.probe_transfer(x, x + 0.01 * rng.normal(size=x.shape), state)  # the same code in both
    assert same["probe_text_to_text"] > 0.95 and same["probe_text_to_image"] > 0.95
    noise = rep.probe_transfer(x, rng.normal(size=x.shape), state)
    assert noise["probe_text_to_text"] > 0.95  # the text probe itself is good ...
    assert noise["probe_text_to_image"] < 0.6  # ... and means nothing on unrelated image vectors
    assert noise["probe_image_to_image"] < 0.6
    assert noise["probe_same_modality"] == pytest.approx((noise["probe_text_to_text"] + noise["probe_image_to_image"]) / 2)
    assert 0.2 < noise["probe_chance"] < 0.5


def test_probe_only_scores_masked_slots():
    rng = np.random.default_rng(8)
    x, labels = _separable(80, rng)
    garbage = rng.integers(0, 3, size=80)
    mask = np.zeros((80, 2), bool)
    mask[:, 0] = True  # slot 1 holds random labels and is never scored
    state = rep.StateLabels(np.stack([labels, garbage], axis=1), mask, 3, "test")
    assert rep.probe_transfer(x, x, state)["probe_text_to_image"] > 0.95


def test_probe_needs_enough_rows():
    state = rep.StateLabels(np.zeros((3, 1), int), np.ones((3, 1), bool), 3, "test")
    with pytest.raises(ValueError, match="at least 4"):
        rep.probe_transfer(np.zeros((3, 2)), np.zeros((3, 2)), state)


def test_shell_and_chess_state_labels():
    shell = rep.state_labels("shell", [{"final_state": 3}, {"final_state": "1"}])
    assert shell.labels.tolist() == [[2], [0]] and shell.mask.all() and shell.classes == 3
    start = "rnbqkbnr/pppppppp/8/8/8/8/PPPPPPPP/RNBQKBNR w KQkq - 0 1"
    after = "rnbqkbnr/pppppppp/8/8/4P3/8/PPPP1PPP/RNBQKBNR b KQkq - 0 1"
    chess = rep.state_labels("chess", [{"example_id": "c", "initial_state": start, "final_state": after,
                                       "actions": ["e2e4"]}])
    assert chess.labels.shape == (1, 64) and chess.classes == 13
    e4, e2 = 4 * 8 + 4, 6 * 8 + 4  # FEN order a8..h1
    assert sorted(np.flatnonzero(chess.mask[0])) == [e4, e2]
    assert rep.CHESS_SQUARE_CLASSES[chess.labels[0, e4]] == "P" and rep.CHESS_SQUARE_CLASSES[chess.labels[0, e2]] == "."
    assert chess.markers == ["P"]
    with pytest.raises(ValueError, match="outside 1-3"):
        rep.state_labels("shell", [{"final_state": 4}])
    with pytest.raises(ValueError, match="unknown domain"):
        rep.state_labels("go", [])


# -- on a tiny model ----------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shell_rows(shell_dataset_dir):
    from data_gen.loader import load_split
    from data_gen.schema import select_prefixes

    return select_prefixes(load_split("shell", str(shell_dataset_dir), split="train", images=True), 4, 12)


@pytest.mark.parametrize("family", ["gemma3", "qwen2_5_vl"])
def test_action_span_holds_the_actions_and_every_image_token(tiny_model_factory, shell_rows, family):
    from models.loading import load_model_and_processor

    model, processor = load_model_and_processor(str(tiny_model_factory(family)), dtype="float32")
    tokenizer = processor.tokenizer
    text_prompts, image_prompts = rep.paired_prompts(shell_rows[:2], "shell")
    captured = {}
    original = model.forward

    def spy(**kwargs):
        captured.setdefault("ids", []).append(kwargs["input_ids"])
        captured.setdefault("mask", []).append(kwargs["attention_mask"])
        return original(**kwargs)

    model.forward = spy
    text = rep.pooled_hidden_states(model, processor, text_prompts, batch_size=2)
    image = rep.pooled_hidden_states(model, processor, image_prompts, batch_size=2)
    model.forward = original
    layers = model.config.get_text_config().num_hidden_layers + 1
    assert text.action_mean.shape == (layers, 2, model.config.get_text_config().hidden_size)
    assert image.last_token.shape == text.last_token.shape
    # the span of a text prompt decodes to its action lines
    texts = [processor.apply_chat_template(p["prompt"], add_generation_prompt=True, tokenize=False)
             for p in text_prompts]
    encoded = processor(text=texts[:1], return_offsets_mapping=True)
    offsets = encoded["offset_mapping"][0]
    first, last = rep.action_token_span(offsets, *rep.action_char_span(texts[0], rep._question_of(text_prompts[0])), 0)
    decoded = tokenizer.decode(encoded["input_ids"][0][first:last]).split()
    assert " ".join(decoded) == " ".join(shell_rows[0]["actions"])
    assert last - first == text.span_lengths[0]
    # the span of an image prompt holds every image token of the prompt
    image_token = processor.image_token_id if hasattr(processor, "image_token_id") else tokenizer.image_token_id
    for row in range(2):
        ids = captured["ids"][1][row][captured["mask"][1][row].bool()]  # the prompt's own tokens
        positions = (ids == image_token).nonzero().flatten().tolist()
        first, last = image.spans[row]
        assert len(positions) >= 4 and first <= min(positions) and max(positions) < last
        assert last - first > len(positions)  # the captions are in it too


def test_span_errors():
    with pytest.raises(ValueError, match="no action list"):
        rep.action_char_span("no marker here? question", "question")
    with pytest.raises(ValueError, match="no token"):
        rep.action_token_span([(0, 3), (3, 5)], 10, 12, 0)


def test_represent_end_to_end(tiny_gemma3_dir, shell_rows):
    from models.loading import load_model_and_processor

    model, processor = load_model_and_processor(str(tiny_gemma3_dir), dtype="float32")
    model.train()
    result = rep.represent(model, processor, shell_rows, "shell", batch_size=5, folds=3)
    assert model.training  # the mode is put back
    layers = model.config.get_text_config().num_hidden_layers + 1
    assert [r["layer"] for r in result.records] == list(range(layers)) and result.layers == layers
    for record in result.records:
        for figures in (record, record["last_token"]):
            assert set(figures) >= {"cka", "cka_shuffled", "mean_cosine", "probe_text_to_image",
                                    "probe_image_to_text", "probe_same_modality", "probe_chance"}
            assert 0.0 <= figures["cka"] <= 1.0 + 1e-9 and -1.0 <= figures["mean_cosine"] <= 1.0 + 1e-9
            assert 0.0 <= figures["probe_text_to_image"] <= 1.0
    assert result.text.action_mean.shape[1] == len(shell_rows) == len(result.example_ids)
    again = rep.represent(model, processor, shell_rows, "shell", batch_size=3, folds=3)
    np.testing.assert_allclose(again.text.action_mean, result.text.action_mean, atol=1e-5)  # batching-independent


def test_represent_bad_input(tiny_gemma3_dir, shell_rows):
    from models.loading import load_model_and_processor

    model, processor = load_model_and_processor(str(tiny_gemma3_dir), dtype="float32")
    with pytest.raises(ValueError, match="at least 4"):
        rep.represent(model, processor, shell_rows[:3], "shell")
    empty = [dict(row, actions=[], states=row["states"][:1], final_state=row["states"][0]) for row in shell_rows[:4]]
    with pytest.raises(ValueError, match="at least one action"):
        rep.represent(model, processor, empty, "shell")
