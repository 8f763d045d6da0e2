"""numba's kernel cache is dropped when any kernel source changes (numba alone would keep a
caller's stale code when only a callee's file changed)."""

from __future__ import annotations

from pathlib import Path

import pytest

from groundstation.sim import kernel_cache


@pytest.fixture
def sim_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    for name in kernel_cache.KERNEL_SOURCES:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text(f"# {name}\n")
    return tmp_path


def _cached(sim_dir: Path) -> list[str]:
    cache = sim_dir / "__pycache__"
    cache.mkdir(exist_ok=True)
    names = ["inner_loop.run_ticks-1.py311.nbi", "inner_loop.run_ticks-1.py311.1.nbc",
             "estimator_kernel.step-2.py311.nbi", "other.thing-3.py311.nbi"]
    for n in names:
        (cache / n).write_bytes(b"x")
    return names


def test_a_callee_edit_drops_every_kernels_cache_and_an_unchanged_tree_keeps_it(sim_dir):
    _cached(sim_dir)
    assert kernel_cache.invalidate_stale(sim_dir)  # no fingerprint yet: built by whom?
    left = sorted(p.name for p in (sim_dir / "__pycache__").iterdir())
    assert left == [kernel_cache.FINGERPRINT_NAME, "other.thing-3.py311.nbi"]

    _cached(sim_dir)
    assert not kernel_cache.invalidate_stale(sim_dir)  # same sources: the cache stays
    assert (sim_dir / "__pycache__" / "inner_loop.run_ticks-1.py311.nbi").exists()

    (sim_dir / "sensors_kernel.py").write_text("GAIN = 2.0\n")  # a callee only
    assert kernel_cache.invalidate_stale(sim_dir)
    assert not (sim_dir / "__pycache__" / "inner_loop.run_ticks-1.py311.nbi").exists()
    assert not (sim_dir / "__pycache__" / "estimator_kernel.step-2.py311.nbi").exists()


def test_the_installed_tree_is_fingerprinted_as_it_is() -> None:
    stamp = kernel_cache.SIM_DIR / "__pycache__" / kernel_cache.FINGERPRINT_NAME
    assert stamp.read_text().strip() == kernel_cache.fingerprint()
