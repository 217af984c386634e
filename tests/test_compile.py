"""The compiled-library cache and the virtual-machine fallback."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import cabctl.compile as cc


def small_function() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("cabctl_test_f", [x], [ca.sin(x) * ca.sumsqr(x)])


def test_compiles_once_and_reuses_the_library(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    f = small_function()
    g = cc.compiled(f)
    assert g.is_a("External")
    libraries = list(tmp_path.glob("*.so"))
    assert len(libraries) == 1
    stamp = libraries[0].stat().st_mtime_ns
    h = cc.compiled(small_function())  # same content: same key, no rebuild
    assert libraries[0].stat().st_mtime_ns == stamp
    x = np.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose(np.asarray(h(x)).ravel(), np.asarray(f(x)).ravel(), rtol=1e-15)


def test_falls_back_to_the_virtual_machine_with_one_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    monkeypatch.setattr(cc, "_warned", False)
    f = small_function()
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        g = cc.compiled(f)
    assert g is f
    assert not list(tmp_path.glob("*.so"))  # nothing half-written left behind
    assert not list(tmp_path.glob("*.tmp"))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cc.compiled(f) is f  # warned once only


def test_rejected_tuned_flags_retry_with_portable_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    monkeypatch.setattr(cc, "CFLAGS", ("-O3", "--no-such-flag-for-cabctl", "-fPIC", "-shared"))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # compiled, so no virtual-machine warning
        g = cc.compiled(small_function())
    assert g.is_a("External")
    assert len(list(tmp_path.glob("*.so"))) == 1
    assert not list(tmp_path.glob("*.tmp"))


def test_cache_key_names_the_processor(tmp_path, monkeypatch):
    """-march=native code must not be loaded on another processor sharing the cache."""
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    cc.compiled(small_function())
    monkeypatch.setattr(cc, "_processor", lambda: "some other processor")
    cc.compiled(small_function())
    assert len(list(tmp_path.glob("*.so"))) == 2


def test_threads_building_the_same_library_at_once(tmp_path, monkeypatch):
    """Concurrent builds of one library (threads of one process) each get their own
    partial file; all succeed and one library is left."""
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    with ThreadPoolExecutor(max_workers=4) as pool:
        built = list(pool.map(lambda _: cc.compiled(small_function()), range(4)))
    assert all(g.is_a("External") for g in built)
    assert len(list(tmp_path.glob("*.so"))) == 1
    assert not list(tmp_path.glob("*.tmp"))
