"""The TOC cache: where it is, when there is none, and that cflib's cache of the fake's TOCs
gives back the same tables on the next connection."""

from __future__ import annotations

import logging

from groundstation.link import toc_cache
from tests.conftest import connected, unique_uri


def test_hardware_gets_a_created_cache_directory_and_sim_none(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert toc_cache.default_dir() == tmp_path / "xdg" / "groundstation" / "toc"
    assert toc_cache.cache_dir(simulated=True) is None
    assert toc_cache.cache_dir(simulated=False, configured="") is None
    made = toc_cache.cache_dir(simulated=False)
    assert made == str(tmp_path / "xdg" / "groundstation" / "toc")
    assert (tmp_path / "xdg" / "groundstation" / "toc").is_dir()
    mine = tmp_path / "mine"
    assert toc_cache.cache_dir(simulated=False, configured=str(mine)) == str(mine)
    blocked = tmp_path / "file"
    blocked.write_text("not a directory")
    assert toc_cache.cache_dir(simulated=False, configured=str(blocked / "toc")) is None


def test_only_the_no_cache_warning_is_quietened(caplog):
    toc_cache.quiet_uncached_warning()
    toc_cache.quiet_uncached_warning()  # once is enough; twice adds nothing
    logger = logging.getLogger(toc_cache.CFLIB_TOC_LOGGER)
    assert sum(isinstance(f, type(toc_cache._FILTER)) for f in logger.filters) == 1
    with caplog.at_level(logging.WARNING, logger=toc_cache.CFLIB_TOC_LOGGER):
        logger.warning("Could not save cache, no writable directory")
        logger.warning("Could not save cache to file [x]: disk full")
    assert [r.getMessage() for r in caplog.records] == [
        "Could not save cache to file [x]: disk full"]


def test_a_cached_toc_is_the_same_toc_on_the_next_connection(tmp_path):
    """cflib names the files by the TOC's CRC; the fake's CRC is computed over its TOC, so
    the cached tables are the fake's own, and a changed TOC would get a new file."""
    with connected(unique_uri(), cache_dir=str(tmp_path)) as scf:
        first_log = sorted(scf.cf.log.toc.toc)
        first_params = sorted(scf.cf.param.toc.toc)
        n_log = sum(len(g) for g in scf.cf.log.toc.toc.values())
    files = sorted(p.name for p in tmp_path.glob("*.json"))
    assert len(files) == 2  # the log TOC and the param TOC
    with connected(unique_uri(), cache_dir=str(tmp_path)) as scf:
        assert sorted(scf.cf.log.toc.toc) == first_log
        assert sorted(scf.cf.param.toc.toc) == first_params
        assert sum(len(g) for g in scf.cf.log.toc.toc.values()) == n_log
        assert scf.cf.log.toc.get_element("pid_rate", "pitch_outI") is not None
    assert sorted(p.name for p in tmp_path.glob("*.json")) == files
