"""The OpenAI-compatible backend against a local chat/completions server on 127.0.0.1 (http.server in a thread)."""

import base64
import io
import json
import re
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from PIL import Image

from evaluation import runner
from evaluation.cli import build_config, build_parser
from evaluation.backends import build_backend
from evaluation.openai_backend import OpenAIBackend, RequestFailed, image_data_url, server_message
from evaluation.responses import read_records

MAX_REQUESTS = 200


class FakeChatServer:
    """Answers shell prompts deterministically: right when the initial state is odd, wrong otherwise; image
    prompts get FINAL ANSWER: 1 and perception prompts `1 swap 2`. The first request fails with a 500."""

    def __init__(self, fail_first=1, always_fail=False, status=500, error_body=b'{"error": "refused"}'):
        self.requests, self.failures_left, self.always_fail, self.status = [], fail_first, always_fail, status
        self.error_body = error_body
        self.refuse_after = None  # answer this many requests, then fail every later one
        self.refuse_only = None  # fail only the request of this number (1-based)
        self.answer_delay_s = 0.0  # how long each answer takes
        self.hold_until = 0  # the first requests wait until this many have arrived (10 s at most)
        self.answered = []  # the bodies of the requests answered with a 200
        self.finish_reason = "stop"  # "length" says max_tokens cut the answer
        self.lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                with server.lock:
                    server.requests.append((self.path, self.headers.get("Authorization"), body))
                    number = len(server.requests)
                    fail = (server.always_fail or server.failures_left > 0 or number > MAX_REQUESTS
                            or (server.refuse_after is not None and number > server.refuse_after)
                            or number == server.refuse_only)
                    server.failures_left -= 1
                deadline = time.monotonic() + 10
                while len(server.requests) < server.hold_until and time.monotonic() < deadline:
                    time.sleep(0.01)
                if fail:
                    self.send_response(server.status)
                    self.end_headers()
                    self.wfile.write(server.error_body)
                    return
                time.sleep(server.answer_delay_s)
                with server.lock:
                    server.answered.append(body)
                payload = json.dumps({"choices": [{"message": {"role": "assistant", "content": server.answer(body)},
                                                   "finish_reason": server.finish_reason}]})
                self.send_response(200)
                self.send_header("Content-Type", "application/json")
                self.end_headers()
                self.wfile.write(payload.encode())

        self.httpd = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.httpd.timeout = 5
        self.url = f"http://127.0.0.1:{self.httpd.server_address[1]}/v1"
        self.thread = threading.Thread(target=self.httpd.serve_forever, daemon=True)

    @staticmethod
    def answer(body):
        parts = body["messages"][-1]["content"]
        images = [p for p in parts if p["type"] == "image_url"]
        for part in images:
            url = part["image_url"]["url"]
            assert url.startswith("data:image/png;base64,")
            Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1]))).verify()
        text = "".join(p.get("text", "") for p in parts)
        if "interprets image-based actions" in text:
            return "1 swap 2"
        if images:
            return "FINAL ANSWER: 1"
        ball = int(re.search(r"The initial state is: (\d)", text).group(1))
        odd = ball % 2 == 1
        for a, b in re.findall(r"^(\d) swap (\d)$", text, re.M):
            ball = int(b) if ball == int(a) else int(a) if ball == int(b) else ball
        return f"Step by step.\nFINAL ANSWER: {ball if odd else ball % 3 + 1}"

    def __enter__(self):
        self.thread.start()
        return self

    def __exit__(self, *exc):
        self.httpd.shutdown()
        self.httpd.server_close()


def _config(out, data, url, *flags):
    args = build_parser().parse_args(["run", "--model", "served-model", "--output", str(out), "--data", str(data),
                                      "--backend", "openai", "--base-url", url, "--domains", "shell",
                                      "--no-progress", *flags])
    return build_config(args)


def test_api_backend_scores_match_the_server(tmp_path, shell_dataset_dir, monkeypatch):
    monkeypatch.setenv("MET_TEST_KEY", "secret")
    with FakeChatServer() as server:
        config = _config(tmp_path / "run", shell_dataset_dir, server.url, "--modalities", "text", "image",
                         "--prompt", "chain-of-thought", "cascaded", "--limit", "6", "--num-actions", "3")
        backend = OpenAIBackend(server.url, "served-model", api_key_env="MET_TEST_KEY", concurrency=3, backoff_s=0.01)
        summary = runner.run(config, backend=backend)
    text = read_records(tmp_path / "run" / "responses" / "shell-text_chain-of-thought.jsonl")[0]
    expected = sum(r["initial_state"] % 2 == 1 for r in text) / len(text)
    assert summary["shell-text:chain-of-thought"]["accuracy"] == pytest.approx(expected)
    assert summary["shell-text:chain-of-thought"]["count"] == 6
    cascaded = read_records(tmp_path / "run" / "responses" / "shell-image_cascaded.jsonl")[0]
    actions = [a for r in cascaded for a in r["actions"]]
    assert summary["shell-image:cascaded"]["perception_accuracy"] == pytest.approx(actions.count("1 swap 2") / len(actions))
    assert all(r["cascaded_actions"] == ["1 swap 2"] * 3 for r in cascaded)
    distinct_images = len(set(actions))
    # 6 text + 6 image + 6 cascaded tracking requests, each distinct swap image perceived once, one retried failure
    assert len(server.requests) == 18 + distinct_images + 1
    path, auth, body = server.requests[-1]
    assert path == "/v1/chat/completions" and auth == "Bearer secret"
    assert body["temperature"] == 0 and body["model"] == "served-model" and body["seed"] == 0


def test_failed_requests_are_recorded_then_retried_on_resume(tmp_path, shell_dataset_dir):
    out = tmp_path / "run"
    with FakeChatServer(always_fail=True) as server:
        config = _config(out, shell_dataset_dir, server.url, "--modalities", "text", "--limit", "3")
        backend = OpenAIBackend(server.url, "m", api_key_env=None, concurrency=2, max_retries=1, backoff_s=0.01)
        summary = runner.run(config, backend=backend)
        assert summary["shell-text"]["errors"] == 3 and summary["shell-text"]["count"] == 0
        assert len(server.requests) == 6  # each request tried twice
        assert server.requests[0][1] is None  # no key configured, no Authorization header
        with pytest.raises(RequestFailed, match="HTTP 500"):
            backend.complete({"prompt": [{"role": "user", "content": "hi"}]}, 4)
        server.always_fail = False
        summary = runner.run(config, resume=True, backend=backend)
    assert summary["shell-text"]["errors"] == 0 and summary["shell-text"]["count"] == 3
    records = read_records(out / "responses" / "shell-text.jsonl")[0]
    assert len(records) == 6 and all(r["finished"] for r in records[3:])


def test_refused_key_stops_the_run_with_one_error_and_resume_goes_on(tmp_path, shell_dataset_dir, monkeypatch):
    monkeypatch.delenv("MET_TEST_KEY", raising=False)
    out = tmp_path / "run"
    with FakeChatServer(fail_first=0, status=401) as server:
        config = _config(out, shell_dataset_dir, server.url, "--modalities", "text", "--limit", "8",
                         "--api-key-env", "MET_TEST_KEY")
        backend = OpenAIBackend(server.url, "m", api_key_env="MET_TEST_KEY", concurrency=1, max_retries=3,
                                backoff_s=0.01)
        server.refuse_after = 2
        with pytest.raises(runner.EvaluationError, match=r"HTTP 401 .*\$MET_TEST_KEY is not set"):
            runner.run(config, backend=backend)
        server.refuse_after = None
        # the refusal is not retried, and none of the five examples still queued is sent
        assert len(server.requests) == 3
        assert not (out / "summary.json").exists()
        summary = runner.run(config, resume=True, backend=backend)
    assert summary["shell-text"]["count"] == 8 and summary["shell-text"].get("errors", 0) == 0
    assert len(server.requests) == 3 + 6  # the two answers saved before the refusal were kept


def test_request_seed_none_sends_no_seed(tmp_path, shell_dataset_dir):
    prompt = {"prompt": [{"role": "user", "content": [{"type": "text", "text": "The initial state is: 1\n"}]}]}
    with FakeChatServer(fail_first=0) as server:
        for flag, seed in (("none", None), ("7", 7)):
            backend = build_backend(_config(tmp_path / "run", shell_dataset_dir, server.url, "--request-seed", flag))
            backend.max_retries = 0
            assert backend.complete(prompt, 4).endswith("FINAL ANSWER: 1")
            assert server.requests[-1][2].get("seed", "not sent") == ("not sent" if seed is None else seed)


@pytest.mark.parametrize("status,body,message", [
    # transformers serve: a model other than the one it serves
    (400, b'{"detail": "Server is pinned to \'tiny\'; requested \'m\'."}', "Server is pinned to 'tiny'; requested 'm'."),
    # vLLM and OpenAI: an unknown model
    (404, b'{"error": {"message": "The model `m` does not exist.", "type": "NotFoundError", "code": 404}}',
     "The model `m` does not exist."),
    # a too long prompt, in vLLM's older error shape
    (400, b'{"object": "error", "message": "This model\'s maximum context length is 8192 tokens.\\nHowever...",'
          b' "code": 400}', "This model's maximum context length is 8192 tokens. However..."),
    # a field the server does not take (FastAPI's validation errors)
    (422, b'{"detail": [{"loc": ["body", "seed"], "msg": "Extra inputs are not permitted"}]}',
     "Extra inputs are not permitted"),
    (413, b"<html>\n<body>Request Entity Too Large</body>\n</html>", "<html> <body>Request Entity Too Large</body> </html>"),
])
def test_rejected_request_stops_the_run_with_the_servers_message(status, body, message, tmp_path, shell_dataset_dir):
    """A request the server refuses as such is neither retried nor recorded as a failure per example: the run stops
    with one line naming the status and the server's message, and --resume goes on from the answers saved."""
    out = tmp_path / "run"
    with FakeChatServer(fail_first=0, status=status, error_body=body) as server:
        config = _config(out, shell_dataset_dir, server.url, "--modalities", "text", "--limit", "8")
        backend = OpenAIBackend(server.url, "m", api_key_env=None, concurrency=1, max_retries=3, backoff_s=0.01)
        server.refuse_after = 2
        with pytest.raises(runner.EvaluationError) as caught:
            runner.run(config, backend=backend)
        assert str(caught.value) == f"shell-text: HTTP {status} from {server.url}/chat/completions: {message}"
        assert "\n" not in str(caught.value)
        assert len(server.requests) == 3  # not retried, and none of the five examples still queued was sent
        records = read_records(out / "responses" / "shell-text.jsonl")[0]
        assert len(records) == 2 and all(r["finished"] for r in records)
        assert not (out / "summary.json").exists()
        server.refuse_after = None
        summary = runner.run(config, resume=True, backend=backend)
    assert summary["shell-text"]["count"] == 8 and summary["shell-text"]["errors"] == 0
    assert len(server.requests) == 3 + 6


def test_answers_in_flight_at_a_refusal_are_saved(tmp_path, shell_dataset_dir):
    """The first request is refused while two others are in flight: their answers, which come after the refusal,
    are saved, the refused example gets no failure record, and the requests still queued are not sent."""
    out = tmp_path / "run"
    with FakeChatServer(fail_first=0, status=404, error_body=b'{"error": {"message": "no such model"}}') as server:
        config = _config(out, shell_dataset_dir, server.url, "--modalities", "text", "--limit", "20")
        backend = OpenAIBackend(server.url, "m", api_key_env=None, concurrency=3, backoff_s=0.01)
        server.refuse_only, server.answer_delay_s, server.hold_until = 1, 0.5, 3
        with pytest.raises(runner.EvaluationError, match="HTTP 404 .*: no such model$"):
            runner.run(config, backend=backend)
    assert len(server.requests) == 3 and len(server.answered) == 2
    records = read_records(out / "responses" / "shell-text.jsonl")[0]
    assert len(records) == 2 and all(r["finished"] for r in records)


def test_server_message_reads_the_error_shapes():
    assert server_message(b'{"error": {"message": "  bad\\n  model "}}') == "bad model"
    assert server_message(b'{"error": "engine died"}') == "engine died"
    assert server_message(b'{"detail": "too long"}') == "too long"
    assert server_message(b"") == "no detail"
    assert server_message(b"x" * 1000).endswith("...") and len(server_message(b"x" * 1000)) == 300


def test_images_are_sent_as_the_local_processor_sees_them():
    """A transparent background is composited onto white, as the transformers image processors do, instead of the
    black a server's plain RGB decoding would give it; opaque images are sent unchanged."""
    from transformers.image_transforms import convert_to_rgb

    def decoded(url):
        assert url.startswith("data:image/png;base64,")
        return Image.open(io.BytesIO(base64.b64decode(url.split(",", 1)[1])))

    rgba = Image.new("RGBA", (8, 8), (0, 0, 0, 0))
    rgba.paste((200, 30, 30, 255), (0, 0, 8, 4))
    palette = rgba.convert("RGB").convert("P")
    palette.info["transparency"] = 0
    for image in (rgba, rgba.convert("LA"), palette):
        sent = decoded(image_data_url(image))
        assert sent.mode == "RGB" and sent.tobytes() == convert_to_rgb(image, return_numpy=True).tobytes()
    assert decoded(image_data_url(rgba)).getpixel((0, 7)) == (255, 255, 255)
    opaque = rgba.convert("RGB")
    assert decoded(image_data_url(opaque)).tobytes() == opaque.tobytes()


def test_finish_reason_length_counts_as_truncated(tmp_path, shell_dataset_dir):
    with FakeChatServer(fail_first=0) as server:
        config = _config(tmp_path / "cut", shell_dataset_dir, server.url, "--modalities", "text", "--limit", "4",
                         "--num-actions", "3", "--api-key-env", "")
        summary = runner.run(config)
        assert summary["shell-text"]["truncated"] == 0 and summary["shell-text"]["errors"] == 0
        server.finish_reason = "length"
        config = _config(tmp_path / "cut2", shell_dataset_dir, server.url, "--modalities", "text", "--limit", "4",
                         "--num-actions", "3", "--api-key-env", "")
        summary = runner.run(config)
    assert summary["shell-text"]["truncated"] == 4 and summary["shell-text"]["count"] == 4
    records, _ = read_records(tmp_path / "cut2" / "responses" / "shell-text.jsonl")
    assert [record["truncated"] for record in records] == [True] * 4
    assert {body["max_tokens"] for body in server.answered} == {4096}  # the evaluator's default budget
