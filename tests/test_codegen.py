"""The compiled-library cache and the virtual-machine fallback."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

import cabctl.sim.codegen as codegen
import cabctl.sim.library_cache as library_cache


def small_function() -> ca.Function:
    x = ca.SX.sym("x", 3)
    return ca.Function("cabctl_test_f", [x], [ca.sin(x) * ca.sumsqr(x)])


def test_compiles_once_and_reuses_the_library(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    f = small_function()
    g = codegen.compiled(f)
    assert g.is_a("External")
    libraries = list(tmp_path.glob("*.so"))
    assert len(libraries) == 1
    stamp = libraries[0].stat().st_mtime_ns
    h = codegen.compiled(small_function())  # same content: same key, no rebuild
    assert libraries[0].stat().st_mtime_ns == stamp
    x = np.array([0.3, -1.2, 2.0])
    np.testing.assert_allclose(np.asarray(h(x)).ravel(), np.asarray(f(x)).ravel(), rtol=1e-15)


def test_falls_back_to_the_virtual_machine_with_one_warning(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")  # a "compiler" that always fails
    monkeypatch.setattr(codegen, "_warned", False)
    f = small_function()
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        g = codegen.compiled(f)
    assert g is f
    assert not list(tmp_path.glob("*.so"))  # nothing half-written left behind
    assert not list(tmp_path.glob("*.tmp"))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert codegen.compiled(f) is f  # warned once only


def test_rejected_tuned_flags_retry_with_portable_ones(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    monkeypatch.setattr(codegen, "CFLAGS", ("-O3", "--no-such-flag-for-cabctl", "-fPIC", "-shared"))
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # compiled, so no virtual-machine warning
        g = codegen.compiled(small_function())
    assert g.is_a("External")
    assert len(list(tmp_path.glob("*.so"))) == 1
    assert not list(tmp_path.glob("*.tmp"))


def test_cache_key_names_the_processor(tmp_path, monkeypatch):
    """-march=native code must not be loaded on another processor sharing the cache."""
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    codegen.compiled(small_function())
    monkeypatch.setattr(library_cache, "_processor", lambda: "some other processor")
    codegen.compiled(small_function())
    assert len(list(tmp_path.glob("*.so"))) == 2


def test_threads_building_the_same_library_at_once(tmp_path, monkeypatch):
    """Concurrent builds of one library (threads of one process) each get their own
    partial file; all succeed and one library is left."""
    from concurrent.futures import ThreadPoolExecutor

    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    with ThreadPoolExecutor(max_workers=4) as pool:
        built = list(pool.map(lambda _: codegen.compiled(small_function()), range(4)))
    assert all(g.is_a("External") for g in built)
    assert len(list(tmp_path.glob("*.so"))) == 1
    assert not list(tmp_path.glob("*.tmp"))


def damped_step() -> ca.Function:
    """A small step with every kind of argument: a carried state (2,), a carried
    accumulator, a per-step input (1, 2), a constant (2,); a per-step output (2, 2)."""
    x, acc = ca.SX.sym("x", 2), ca.SX.sym("acc")
    u, theta = ca.SX.sym("u", 1, 2), ca.SX.sym("theta", 2)
    x_next = ca.vertcat(x[0] + 0.1 * x[1], x[1] - 0.1 * (theta[0] * x[0] + theta[1] * x[1]))
    x_next = x_next + ca.vertcat(0, u[0] + ca.sin(u[1]))
    record = ca.horzcat(x, x_next)
    return ca.Function(
        "cabctl_test_step",
        [x, acc, u, theta],
        [x_next, record, acc + ca.sumsqr(x)],
        ["x", "acc", "u", "theta"],
        ["x_next", "record", "acc_next"],
    )


def chain_inputs(n: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    return [rng.normal(size=2), 0.5, rng.normal(size=(1, 2 * n)), np.array([2.0, 0.3])]


def test_compiled_chain_equals_the_loop_and_mapaccum_bit_for_bit(tmp_path, monkeypatch):
    """The C loop computes what a loop over the compiled step and CasADi's mapaccum,
    compiled, compute: the same operations in the same order, so identical to the last bit
    (an odd n checks which ping-pong buffer holds the final state). CasADi's virtual
    machine agrees to round-off (the C compiler may fuse a multiply-add)."""
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    step, n = damped_step(), 7
    carried = {0: 0, 1: 2}
    fast = codegen.compiled_chain(step, n, carried, constant=(3,), name="cabctl_test_chain")
    assert fast.is_a("External")
    assert fast.name_in() == step.name_in() and fast.name_out() == step.name_out()
    assert fast.size_in(2) == (1, 2 * n) and fast.size_out(1) == (2, 2 * n)
    x0, acc0, u, theta = chain_inputs(n)
    got = [np.asarray(v) for v in fast(x0, acc0, u, theta)]
    one_step = codegen.compiled(step)
    x, acc, records = x0, acc0, []
    for k in range(n):
        x, record, acc = (np.asarray(v) for v in one_step(x, acc, u[:, 2 * k : 2 * k + 2], theta))
        records.append(record)
    mapaccum = codegen.compiled(
        codegen.chain(step, n, carried, constant=(3,), name="cabctl_test_map")
    )
    vm = codegen.chain(step, n, carried, constant=(3,))
    for j, loop in enumerate([x, np.hstack(records), acc]):
        np.testing.assert_array_equal(got[j], loop)
        np.testing.assert_array_equal(got[j], np.asarray(mapaccum(x0, acc0, u, theta)[j]))
        np.testing.assert_allclose(np.asarray(vm(x0, acc0, u, theta)[j]), loop, rtol=1e-13)


def test_compiled_chain_falls_back_to_mapaccum(tmp_path, monkeypatch):
    monkeypatch.setenv("CABCTL_CACHE", str(tmp_path))
    monkeypatch.setenv("CC", "false")
    monkeypatch.setattr(codegen, "_warned", False)
    with pytest.warns(RuntimeWarning, match="virtual machine"):
        f = codegen.compiled_chain(damped_step(), 3, {0: 0, 1: 2}, constant=(3,))
    assert not f.is_a("External")
    np.testing.assert_allclose(
        np.asarray(f(*chain_inputs(3))[0]),
        np.asarray(
            codegen.chain(damped_step(), 3, {0: 0, 1: 2}, constant=(3,))(*chain_inputs(3))[0]
        ),
        rtol=0,
    )


@pytest.mark.parametrize(
    "n, carried, constant, match",
    [
        (0, {0: 0}, (), "whole number >= 1"),
        (2.5, {0: 0}, (), "whole number >= 1"),
        (3, {0: 1}, (), "differ in shape"),
        (3, {0: 0}, (0,), "both carried and constant"),
    ],
)
def test_chain_rejects_bad_structure(n, carried, constant, match):
    with pytest.raises(ValueError, match=match):
        codegen.chain(damped_step(), n, carried, constant)


def test_compiled_chain_needs_its_own_name():
    step = damped_step()
    with pytest.raises(ValueError, match="other than its step's"):
        codegen.compiled_chain(step, 3, {0: 0, 1: 2}, constant=(3,), name=step.name())
