"""The OpenAI-compatible backend against a local chat/completions server on 127.0.0.1 (http.server in a thread)."""

import base64
import io
import json
import re
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from PIL import Image

from evaluation import runner
from evaluation.cli import build_config, build_parser
from evaluation.openai_backend import OpenAIBackend, RequestFailed
from evaluation.responses import read_records

MAX_REQUESTS = 200


class FakeChatServer:
    """Answers shell prompts deterministically: right when the initial state is odd, wrong otherwise; image
    prompts get FINAL ANSWER: 1 and perception prompts `1 swap 2`. The first request fails with a 500."""

    def __init__(self, fail_first=1, always_fail=False, status=500):
        self.requests, self.failures_left, self.always_fail, self.status = [], fail_first, always_fail, status
        self.refuse_after = None  # answer this many requests, then fail every later one
        self.lock = threading.Lock()
        server = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args):
                pass

            def do_POST(self):
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                with server.lock:
                    server.requests.append((self.path, self.headers.get("Authorization"), body))
                    fail = (server.always_fail or server.failures_left > 0 or len(server.requests) > MAX_REQUESTS
                            or (server.refuse_after is not None and len(server.requests) > server.refuse_after))
                    server.failures_left -= 1
                if fail:
                    self.send_response(server.status)
                    self.end_headers()
                    self.wfile.write(b'{"error": "refused"}')
                    return
                payload = json.dumps({"choices": [{"message": {"role": "assistant", "content": server.answer(body)}}]})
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
    assert body["temperature"] == 0 and body["model"] == "served-model"


def test_failed_requests_are_recorded_then_retried_on_resume(tmp_path, shell_dataset_dir):
    out = tmp_path / "run"
    with FakeChatServer(always_fail=True) as server:
        config = _config(out, shell_dataset_dir, server.url, "--modalities", "text", "--limit", "3")
        backend = OpenAIBackend(server.url, "m", api_key_env=None, concurrency=2, max_retries=1, backoff_s=0.01)
        summary = runner.run(config, backend=backend)
        assert summary["shell-text"]["failed_count"] == 3 and summary["shell-text"]["count"] == 0
        assert len(server.requests) == 6  # each request tried twice
        assert server.requests[0][1] is None  # no key configured, no Authorization header
        with pytest.raises(RequestFailed, match="HTTP 500"):
            backend.complete({"prompt": [{"role": "user", "content": "hi"}]}, 4)
        server.always_fail = False
        summary = runner.run(config, resume=True, backend=backend)
    assert summary["shell-text"]["failed_count"] == 0 and summary["shell-text"]["count"] == 3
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
    assert summary["shell-text"]["count"] == 8 and summary["shell-text"].get("failed_count", 0) == 0
    assert len(server.requests) == 3 + 6  # the two answers saved before the refusal were kept
