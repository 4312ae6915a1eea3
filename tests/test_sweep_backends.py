"""The sweep backends: this machine's processes and a local Ray, on a toy target and real cells."""

from __future__ import annotations

import pytest

from app.jobs.backends import LocalBackend, RayBackend, backend
from tests.conftest import one_ray

TARGET = "tests.sweep_targets:work"


def _collect(b, tmp_path, xs):
    out = {}
    b.map([(f"k{x}", (x, str(tmp_path))) for x in xs], lambda key, result, error: out.__setitem__(key, (result, error)))
    return out


def test_local_reports_an_exception_retries_a_crash_once_and_goes_on(tmp_path):
    out = _collect(LocalBackend(workers=2, target=TARGET), tmp_path, range(1, 8))
    assert set(out) == {f"k{x}" for x in range(1, 8)}
    for x in (1, 2, 4, 6, 7):
        assert out[f"k{x}"] == (2 * x, None)
    assert out["k3"] == (None, "ValueError: three is refused")
    assert out["k5"][0] is None and out["k5"][1] == "the worker died twice (exit code 7)"
    # the exception ran once (it would fail again); the crash ran twice
    assert (tmp_path / "3.calls").read_text().count("call") == 1
    assert (tmp_path / "5.calls").read_text().count("call") == 2


def test_kept_workers_serve_the_next_map_and_end_on_close(tmp_path):
    b = LocalBackend(workers=2, target=TARGET, keep=True)
    first = _collect(b, tmp_path, (1, 2, 4))
    pids = sorted(w.proc.pid for w in b._pool)
    second = _collect(b, tmp_path, (6, 7))
    assert first == {"k1": (2, None), "k2": (4, None), "k4": (8, None)} and second == {"k6": (12, None), "k7": (14, None)}
    assert len(pids) == 2 and sorted(w.proc.pid for w in b._pool) == pids  # the same two processes
    procs = [w.proc for w in b._pool]
    b.close()
    assert b._pool == [] and all(p.poll() is not None for p in procs)
    # a worker that crashed is replaced, and the map goes on with the replacement kept
    out = _collect(b, tmp_path, (5, 8))
    assert out["k8"] == (16, None) and out["k5"][1] == "the worker died twice (exit code 7)"
    assert len(b._pool) == 2 and all(w.proc.poll() is None for w in b._pool)
    b.close()


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="unknown backend 'slurm'"):
        backend("slurm")


@pytest.fixture(scope="module")
def ray_backend(tmp_path_factory):
    with one_ray(tmp_path_factory):
        b = RayBackend("auto", target=TARGET)
        yield b
        b._ray.shutdown()


@pytest.mark.slow
def test_ray_gives_the_local_results_and_reports_failures(tmp_path, ray_backend):
    (tmp_path / "l").mkdir()
    (tmp_path / "r").mkdir()
    local = _collect(LocalBackend(workers=2, target=TARGET), tmp_path / "l", [1, 2, 3, 4])
    remote = _collect(ray_backend, tmp_path / "r", [1, 2, 3, 4])
    assert remote["k1"] == local["k1"] == (2, None) and remote["k4"] == local["k4"] == (8, None)
    assert remote["k3"][0] is None and "three is refused" in remote["k3"][1]


# -- cells end with what runs them -------------------------------------------------------------------

import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from tests.test_api_support import wait_for  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _gone(pid: int) -> bool:
    """The process has ended (no such process, or a zombie nobody reaped yet)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except OSError:
        return True


def test_a_stop_ends_the_running_cells_at_once_and_quietly(tmp_path, capfd):
    started = lambda: len(list(tmp_path.glob("*.pid"))) == 2  # noqa: E731
    results = []
    done = LocalBackend(workers=2, target="tests.sweep_targets:slow").map(
        [(f"k{x}", (x, str(tmp_path))) for x in range(4)], lambda *r: results.append(r), should_stop=started)
    assert done is False and results == []  # stopped mid-cell: no cell ended, none of the others began
    pids = [int(p.read_text()) for p in tmp_path.glob("*.pid")]
    assert len(pids) == 2 and all(_gone(pid) for pid in pids)  # map returns once they have ended
    assert sorted(p.name for p in tmp_path.glob("*.pid")) == ["0.pid", "1.pid"]
    assert "Traceback" not in capfd.readouterr().err


def test_a_cell_process_ends_when_the_process_running_the_sweep_is_killed(tmp_path):
    code = ("import sys; from app.jobs.backends import LocalBackend; "
            "LocalBackend(workers=1, target='tests.sweep_targets:slow').map([('k', (7, sys.argv[1]))], print)")
    parent = subprocess.Popen([sys.executable, "-c", code, str(tmp_path)], cwd=ROOT, stderr=subprocess.PIPE, text=True)
    pid = int(wait_for(lambda: (tmp_path / "7.pid").exists() and (tmp_path / "7.pid").read_text()))
    parent.send_signal(signal.SIGKILL)
    parent.wait()
    wait_for(lambda: _gone(pid), timeout=10)  # the cell would sleep a minute more
    assert "Traceback" not in parent.stderr.read()


def test_a_sweep_runs_as_many_cells_at_once_as_the_memory_holds():
    from app.jobs.backends import CELL_BASE_BYTES, cell_bytes, memory_workers

    walk = cell_bytes("experiment", 13.5)
    assert walk == CELL_BASE_BYTES + 14_500 * 8_000  # the settle's second too
    assert cell_bytes("regular", 120.0) < cell_bytes("experiment", 120.0)
    assert memory_workers(walk, cores=2, available=10 * walk) == 2
    assert memory_workers(walk, cores=2, available=2 * walk) == 1  # 80% of it: one cell
    assert memory_workers(walk, cores=8, available=walk // 2) == 1  # never none
    assert LocalBackend(cell_memory=10 ** 15).workers == 1 and LocalBackend(workers=3, cell_memory=10 ** 15).workers == 3
