"""The sweep backends: this machine's processes and a local Ray, on a toy target and real cells."""

from __future__ import annotations

import pytest

from app.sweep_backends import LocalBackend, RayBackend, backend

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


def test_an_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="unknown backend 'slurm'"):
        backend("slurm")


@pytest.fixture(scope="module")
def ray_backend():
    b = RayBackend("auto", target=TARGET)
    yield b
    b._ray.shutdown()


def test_ray_gives_the_local_results_and_reports_failures(tmp_path, ray_backend):
    (tmp_path / "l").mkdir()
    (tmp_path / "r").mkdir()
    local = _collect(LocalBackend(workers=2, target=TARGET), tmp_path / "l", [1, 2, 3, 4])
    remote = _collect(ray_backend, tmp_path / "r", [1, 2, 3, 4])
    assert remote["k1"] == local["k1"] == (2, None) and remote["k4"] == local["k4"] == (8, None)
    assert remote["k3"][0] is None and "three is refused" in remote["k3"][1]
