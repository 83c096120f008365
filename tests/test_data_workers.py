"""The generator's worker pool: a run finishes (or fails) at any worker count, and stops its workers cleanly."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from data_gen.generate import _collect

ROOT = Path(__file__).resolve().parents[1]


def _default_ctrl_c() -> None:
    # A test runner started in the background of a non-interactive shell ignores SIGINT, and a child inherits
    # that: Python then installs no Ctrl-C handler. These tests stand for a run in a terminal.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _chess_run(out: Path) -> subprocess.Popen:
    """A data_gen run of two workers long enough to be interrupted (about a minute), in its own process group."""
    return subprocess.Popen(
        [sys.executable, "-m", "data_gen", "--domain", "chess", "--output-dir", str(out), "--train", "100000",
         "--validation", "10", "--test", "10", "--num-proc", "2"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=_default_ctrl_c)


def test_collect_asks_for_no_candidate_beyond_those_it_takes():
    pulled = []

    def candidates():
        for index in range(100):
            pulled.append(index)
            yield (1, [f"{index % 3 + 1} swap {(index + 1) % 3 + 1}", str(index)], [1, 2, 3])

    taken, duplicates, _ = _collect(candidates(), {"train": 5, "validation": 1, "test": 1})
    assert [len(taken[s]) for s in ("train", "validation", "test")] == [5, 1, 1] and duplicates == 0
    assert len(pulled) == 7  # an eighth pull would set another batch of workers going only to be thrown away


def _python(code: str, timeout: int) -> subprocess.CompletedProcess:
    """Run `code` in a fresh interpreter; on a hang, fail and kill it with all its workers."""
    process = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        stdout, stderr = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail(f"still running after {timeout} s: the worker pool hung")
    return subprocess.CompletedProcess(process.args, process.returncode, stdout, stderr)


def test_closing_the_source_with_results_in_flight_stops_every_worker():
    """Pool.terminate() with large results in flight deadlocks most of the time here; the pool must never hang."""
    result = _python(
        "import multiprocessing\n"
        "from data_gen.generate import _random_candidates\n"
        "candidates = _random_candidates('shell', 0, 20, 0, 16, 32000, 10**6)\n"  # 32 results of ~250 kB each
        "next(candidates)\n"
        "candidates.close()\n"
        "print(len(multiprocessing.active_children()))\n", timeout=180)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.strip() == "0"


def test_many_workers_on_tiny_data_finish_every_time(tmp_path):
    result = _python(
        "import sys\n"
        "from data_gen.generate import generate_dataset\n"
        "for attempt in range(3):\n"
        f"    summary = generate_dataset('shell', r'{tmp_path}/run%d' % attempt, train=5, validation=1, test=1,\n"
        "                               num_proc=64)\n"
        "    print(summary['rows'])\n", timeout=180)
    assert result.returncode == 0, result.stderr[-2000:]
    assert result.stdout.splitlines() == ["{'train': 5, 'validation': 1, 'test': 1}"] * 3


def test_ctrl_c_stops_a_run_with_its_workers_and_writes_nothing(tmp_path):
    """Ctrl-C reaches the whole process group: the run must stop at once, not wait for a task no worker returns."""
    import psutil

    out = tmp_path / "interrupted"
    process = _chess_run(out)
    try:
        parent, workers = psutil.Process(process.pid), []
        for _ in range(1200):  # until both workers are drawing
            workers = parent.children()
            if len(workers) == 2 or process.poll() is not None:
                break
            time.sleep(0.05)
        assert len(workers) == 2, "the worker pool never started"
        os.killpg(process.pid, signal.SIGINT)
        _, stderr = process.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        process.communicate()
        pytest.fail("still running 60 s after Ctrl-C: the worker pool hung")
    assert process.returncode == 130 and stderr.strip().splitlines()[-1] == "error: interrupted; nothing was written"
    assert list(tmp_path.iterdir()) == []  # no dataset and no staging folder
    for worker in workers:
        assert not worker.is_running() or worker.status() == psutil.STATUS_ZOMBIE


def test_a_chunk_stops_drawing_once_its_caller_stops_wanting_it():
    from data_gen.sources import make_chunk

    task = ("shell", 0, 0, 50, 4, "random")
    assert len(make_chunk(task)) == 50
    assert make_chunk(task, lambda: True) == []


def test_a_pool_that_shuts_down_cuts_its_running_and_queued_tasks_short():
    """On the way out (Ctrl-C, or the run has what it needs) the workers stop drawing: join() then waits for one
    game per worker, not for whole chunks, whose results no one reads."""
    from data_gen.generate import _draw_chunk, _worker_pool

    games = 20_000  # tens of seconds per task if drawn to the end
    with _worker_pool(2) as pool:
        results = [pool.apply_async(_draw_chunk, (("chess", 0, 0, games, 3, "random"),)) for _ in range(4)]
    lengths = [len(result.get(timeout=120)) for result in results]
    assert all(length < games for length in lengths), lengths


def test_ctrl_c_while_the_pool_is_being_built_still_shuts_it_down(tmp_path):
    """The interrupt sent the moment both workers exist often lands inside Pool() itself: the run must still
    exit (before, about one run in five hung at exit on a half-built pool)."""
    import psutil

    for attempt in range(8):
        process = _chess_run(tmp_path / f"run{attempt}")
        parent, deadline = psutil.Process(process.pid), time.monotonic() + 60
        while process.poll() is None and len(parent.children()) < 2 and time.monotonic() < deadline:
            pass  # no sleep: the interrupt should come as soon as the second worker is forked
        os.killpg(process.pid, signal.SIGINT)
        try:
            process.communicate(timeout=30)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.communicate()
            pytest.fail(f"attempt {attempt}: still running 30 s after Ctrl-C")
        assert process.returncode == 130
    assert list(tmp_path.iterdir()) == []
