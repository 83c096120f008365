"""The OpenAI-compatible backend against a real server: `transformers serve` of a tiny checkpoint on 127.0.0.1.

The served model answers every prompt, text and image, of both domains exactly as the in-process hf backend does,
and a request the server refuses stops the run with the server's message. The server is started by the module's
fixture on a free loopback port and stopped by its process group (its model runs in a process of its own).
"""

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
from transformers.utils.import_utils import is_serve_available

if not is_serve_available():
    pytest.skip("the serving extra is not installed (pip install -e '.[serve]')", allow_module_level=True)

import torch  # noqa: E402
from PIL import ImageOps  # noqa: E402

from data_gen.prompts import build_prompt  # noqa: E402
from evaluation import cli, runner  # noqa: E402
from evaluation.responses import read_records  # noqa: E402

READY_TIMEOUT_S = 180  # about 10 s on a quiet 2-core machine: loading torch twice (server and model process)
MAX_NEW_TOKENS = 24
# Left padding in a batch moves the logits by about 3e-6 logit standard deviations (measured in float32 on CPU);
# a gap between the best and the second-best token of 1e-4 standard deviations cannot be closed by that.
MIN_MARGIN = 1e-4


def _env() -> dict:
    # One torch thread, here as in the server: a tiny model gains nothing from more, and on a busy machine their
    # waits for each other make each generation ten times slower.
    env = dict(os.environ, HF_HUB_OFFLINE="1", HF_HUB_DISABLE_UPDATE_CHECK="1", TOKENIZERS_PARALLELISM="false",
               OMP_NUM_THREADS="1")
    env.pop("OPENAI_API_KEY", None)
    return env


@pytest.fixture(scope="module", autouse=True)
def one_torch_thread():
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        yield
    finally:
        torch.set_num_threads(threads)


# `transformers serve`, made to stop with the test process even when that one is killed without cleanup (Linux:
# PR_SET_PDEATHSIG); its model process stops with it.
SERVE = """
import ctypes, os, signal, sys
parent = int(sys.argv.pop(1))
if sys.platform.startswith("linux"):
    ctypes.CDLL(None).prctl(1, signal.SIGTERM)
    if os.getppid() != parent:
        sys.exit(1)
from transformers.cli.transformers import main
main()
"""


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


class Server:
    """`transformers serve MODEL` on 127.0.0.1 in a session of its own, so that stopping its process group also
    stops the model process it spawns. `url` waits for the model to be loaded (`/health`, a deadline)."""

    def __init__(self, model_dir: Path, log_path: Path):
        self.model_dir, self.log_path = model_dir, log_path
        self.process = None
        self._ready = False
        self._start()

    def _start(self) -> None:
        self.port = _free_port()
        command = [sys.executable, "-c", SERVE, str(os.getpid()), "serve", str(self.model_dir), "--host", "127.0.0.1", "--port", str(self.port), "--device", "cpu",
                   "--log-level", "warning"]
        with open(self.log_path, "ab") as log:
            self.process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=_env(),
                                            start_new_session=True)

    def _log_tail(self) -> str:
        return "\n".join(self.log_path.read_text(errors="replace").splitlines()[-15:])

    @property
    def url(self) -> str:
        if not self._ready:
            self._wait_ready()
        return f"http://127.0.0.1:{self.port}/v1"

    def _wait_ready(self) -> None:
        deadline, retries = time.monotonic() + READY_TIMEOUT_S, 2
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                if "address already in use" in self._log_tail().lower() and retries:  # lost the port to a race
                    retries -= 1
                    self._start()
                    continue
                pytest.fail(f"transformers serve exited with code {self.process.returncode}:\n{self._log_tail()}")
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/health", timeout=2) as reply:
                    if json.loads(reply.read()).get("status") == "ok":
                        self._ready = True
                        return
            except OSError:
                pass
            time.sleep(0.2)
        self.stop()
        pytest.fail(f"transformers serve was not ready after {READY_TIMEOUT_S} s:\n{self._log_tail()}")

    def stop(self) -> None:
        if self.process is None:
            return
        for stop_signal, wait_s in ((signal.SIGTERM, 15), (signal.SIGKILL, 15)):
            try:
                os.killpg(self.process.pid, stop_signal)  # the group of the server's own id: it and its children
            except ProcessLookupError:
                pass
            try:
                self.process.wait(timeout=wait_s)
                if stop_signal == signal.SIGKILL:
                    break
            except subprocess.TimeoutExpired:
                continue
        try:  # a child that outlived the server (it exits with its parent, but not at once)
            os.killpg(self.process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.process = None


@pytest.fixture(scope="module")
def served_model_dir(tiny_gemma3_dir, tmp_path_factory):
    """The tiny Gemma 3 with its image projection filled in.

    Gemma 3 initialises the projection from the vision tower into the language model to zeros, so a fresh tiny
    model answers an image prompt the same whatever its images: a server that decoded or resized them differently
    would go unnoticed. Random weights like the rest (std 0.02) make the answers depend on the pixels. The model
    stays otherwise random, which is what keeps its greedy choices clear of ties: its smallest gap between the
    best and the second-best token on the test's prompts is 2e-3 logit standard deviations, 700 times what left
    padding moves, and the test checks it (MIN_MARGIN). Twenty SFT steps would not help: on similar prompts they
    left a smallest gap of 3e-4 and answers alike from one example to the next."""
    from transformers import AutoModelForImageTextToText

    folder = tmp_path_factory.mktemp("served") / "model"
    shutil.copytree(tiny_gemma3_dir, folder)
    model = AutoModelForImageTextToText.from_pretrained(folder)
    projection = model.model.multi_modal_projector.mm_input_projection_weight
    with torch.no_grad():
        projection.copy_(torch.randn(projection.shape, generator=torch.Generator().manual_seed(0)) * 0.02)
    model.save_pretrained(folder)
    return folder


@pytest.fixture(scope="module")
def server(served_model_dir, tmp_path_factory):
    """Started here, ready on first use of `url`, so that the model loads while a test does other work."""
    handle = Server(served_model_dir, tmp_path_factory.mktemp("server") / "server.log")
    try:
        yield handle
    finally:
        handle.stop()


def _run_args(model_dir, out, *data, extra=()):
    return ["run", "--model", str(model_dir), "--output", str(out), "--data", *map(str, data),
            "--modalities", "text", "image", "--limit", "3", "--num-actions", "2",
            "--max-new-tokens", str(MAX_NEW_TOKENS), "--no-progress", *extra]


def _records(run_dir: Path) -> dict:
    """{file name: [record, ...] in example order} (the openai backend saves answers in the order they come)."""
    return {path.name: sorted(read_records(path)[0], key=lambda record: record["index"])
            for path in sorted((run_dir / "responses").glob("*.jsonl"))}


def _prompts(run_dir: Path):
    """(setting key, index, prompt) of every example of a run, built as the runner builds them."""
    config = json.loads((run_dir / "config.json").read_text())
    settings = runner.settings_from_config(config)
    data = runner.RunData(config)
    selections = runner.select_rows(data, settings, config)
    for key, setting in settings.items():
        for index, row in enumerate(selections[(setting.domain, setting.num_actions)]):
            if setting.uses_images:
                row = data.with_images(row, setting.domain, config["split"])
            yield key, index, build_prompt(row, setting.domain, style=setting.style, modality=setting.modality)


def _greedy_alone(model, processor, prompt, images):
    """One prompt, unbatched as the server runs it: the text and the smallest gap (in logit standard deviations)
    between the chosen token and the next best at any step."""
    text = processor.apply_chat_template(prompt["prompt"], add_generation_prompt=True, tokenize=False)
    inputs = processor(text=[text], images=[list(images)] if images else None, return_tensors="pt")
    with torch.no_grad():
        out = model.generate(**inputs, max_new_tokens=MAX_NEW_TOKENS, do_sample=False, output_scores=True,
                             return_dict_in_generate=True)
    margins = []
    for scores in out.scores:
        top = scores[0].topk(2).values
        margins.append(float((top[0] - top[1]) / scores[0].std()))
    new_tokens = out.sequences[0, inputs["input_ids"].shape[1]:]
    return processor.tokenizer.decode(new_tokens, skip_special_tokens=True), min(margins)


def test_served_model_answers_as_the_hf_backend(server, served_model_dir, shell_dataset_dir, chess_dataset_dir,
                                                tmp_path):
    """`python -m evaluation run --backend openai` against `transformers serve` writes the responses and the
    summary.json of the hf backend, on text and image prompts of both domains (the hf backend batches them with
    left padding, the server runs them one at a time)."""
    data = (shell_dataset_dir, chess_dataset_dir)
    assert cli.main(_run_args(served_model_dir, tmp_path / "hf", *data)) == 0
    done = subprocess.run(
        [sys.executable, "-m", "evaluation", *_run_args(served_model_dir, tmp_path / "api", *data,
                                                        extra=("--backend", "openai", "--base-url", server.url))],
        capture_output=True, text=True, env=_env(), timeout=300,
    )
    assert done.returncode == 0, done.stderr[-2000:]

    hf, api = _records(tmp_path / "hf"), _records(tmp_path / "api")
    assert sorted(hf) == ["chess-image.jsonl", "chess-text.jsonl", "shell-image.jsonl", "shell-text.jsonl"]
    assert all(len(records) == 3 and all(r["finished"] for r in records) for records in hf.values())
    assert api == hf
    for name in ("summary.json", "selection.json"):
        assert json.loads((tmp_path / "api" / name).read_text()) == json.loads((tmp_path / "hf" / name).read_text())

    # What makes the equality mean something: no greedy choice was a near-tie, and the answers to image prompts
    # depend on the pixels (mirrored images change them).
    from models.loading import load_model_and_processor

    model, processor = load_model_and_processor(str(served_model_dir))
    model.eval()
    responses = {(name[: -len(".jsonl")], r["index"]): r["response"] for name, records in hf.items() for r in records}
    changed = images = 0
    for key, index, prompt in _prompts(tmp_path / "hf"):
        text, margin = _greedy_alone(model, processor, prompt, prompt.get("images"))
        assert text == responses[key, index]
        assert margin > MIN_MARGIN, f"{key} #{index}: a near-tie ({margin:.1e}); choose another projection seed"
        if prompt.get("images"):
            mirrored, _ = _greedy_alone(model, processor, prompt, [ImageOps.mirror(i) for i in prompt["images"]])
            changed += mirrored != text
            images += 1
    assert images == 6 and changed >= 1  # 3 of the 6 here


def test_unknown_model_name_stops_the_run_with_the_servers_message(server, shell_dataset_dir, tmp_path, capsys):
    out = tmp_path / "run"
    code = cli.main(["run", "--model", "no-such-model", "--output", str(out), "--data", str(shell_dataset_dir),
                     "--domains", "shell", "--modalities", "text", "--limit", "3", "--num-actions", "2",
                     "--backend", "openai", "--base-url", server.url, "--api-key-env", "", "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1
    assert err[0].startswith(f"error: shell-text: HTTP 400 from {server.url}/chat/completions: ")
    assert "requested 'no-such-model'" in err[0]
    assert not (out / "summary.json").exists()
    assert not read_records(out / "responses" / "shell-text.jsonl")[0]  # no failure recorded per example
