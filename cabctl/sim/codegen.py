"""Compile CasADi functions to C once, and cache the shared library on disk.

``compiled(f)`` generates C code for ``f``, keys it by the SHA-256 of that code, the
compiler command, the CasADi version and the processor, and loads ``<cache>/<name>-<key>.so``
-- compiling it with the system C compiler only when it is not there yet. A second process
therefore pays no compile time. Where no C compiler works, it warns once and returns ``f``
itself, evaluated by CasADi's virtual machine (slower, same numbers).

``compiled_chain(step, n, carried, constant)`` compiles a step function repeated ``n``
times -- a simulation's time loop -- as a plain C loop over the step's generated code, the
states carried between steps in two ping-pong buffers and each step reading and writing its
slice of the inputs and outputs in place. It computes what :func:`chain` (CasADi's
``mapaccum``) computes, bit for bit, without ``mapaccum``'s nested copies of every output
(four copies of a recorded history, and a megabyte of work memory, for a 200-step chain).

The library of each function is built and kept by :mod:`cabctl.sim.library_cache`.
"""

from __future__ import annotations

import numbers
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import casadi as ca

from cabctl.sim.library_cache import cache_dir, load_library

__all__ = ["CFLAGS", "PORTABLE_CFLAGS", "c_compiler", "chain", "compiled", "compiled_chain"]

#: Compiler flags: no fast-math, so NaN/inf survive for divergence detection;
#: -fno-semantic-interposition lets the generated helpers (casadi_sq, ...) inline, and
#: -fno-plt calls libm (exp, log, sincos) without the PLT detour (each about 5 % of a step).
CFLAGS = (
    "-O3",
    "-march=native",
    "-fno-math-errno",
    "-fno-semantic-interposition",
    "-fno-plt",
    "-fPIC",
    "-shared",
)
#: Flags any C compiler takes: the retry when :data:`CFLAGS` are rejected.
PORTABLE_CFLAGS = ("-O2", "-fPIC", "-shared")
_warned = False


def c_compiler() -> str | None:
    """The C compiler to use: ``$CC``, else ``cc`` or ``gcc`` on the PATH, else None."""
    for name in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if name and shutil.which(name):
            return name
    return None


def compiled(f: ca.Function) -> ca.Function:
    """``f`` as a compiled, disk-cached external function (or ``f`` itself, with a warning,
    where no C compiler works).

    Tries :data:`CFLAGS` first and, should the compiler reject them, the plain
    :data:`PORTABLE_CFLAGS`; each build is cached under its own key.
    """
    try:
        source = _generated(f)
    except OSError as exc:  # no room for the generated file (a full temporary folder)
        return _fallback(f, f"cannot write the generated C code ({exc.strerror or exc})")
    return _compiled_source(f.name(), source, fallback=f)


def chain(step: ca.Function, n: int, carried: dict[int, int], constant=(), name=None):
    """``step`` repeated ``n`` times, as a CasADi function (``mapaccum``).

    Parameters
    ----------
    step : casadi.Function
        One step, all inputs and outputs dense.
    n : int
        Number of steps.
    carried : dict
        ``{input index: output index}``: each such output of a step is that input of the
        next (a state); the chain takes its initial value and returns its final value.
    constant : sequence of int
        Inputs that every step reads whole (parameters).
    name : str, optional
        The chain's name (default ``<step>_chain``).

    Returns
    -------
    casadi.Function
        Same inputs and outputs as ``step``. A carried input is the initial value and a
        carried output the final one; a constant input is as ``step``'s; every other input
        and output is the steps' columns side by side, ``(rows, n columns)``.
    """
    name = name or f"{step.name()}_chain"
    _check_chain(step, n, carried, constant)
    inputs = list(carried)
    steps = step.mapaccum(f"{name}_steps", n, inputs, [carried[i] for i in inputs])
    args, call = [], []
    for i in range(step.n_in()):
        rows, cols = step.size_in(i)
        per_step = i not in carried and i not in constant
        arg = ca.MX.sym(step.name_in(i), rows, cols * n if per_step else cols)
        args.append(arg)
        call.append(ca.repmat(arg, 1, n) if i in constant else arg)
    outs = steps(*call)
    outs = [outs] if step.n_out() == 1 else outs
    finals = set(carried.values())
    results = [out[:, -step.size_out(j)[1] :] if j in finals else out for j, out in enumerate(outs)]
    return ca.Function(name, args, results, step.name_in(), step.name_out())


def compiled_chain(step: ca.Function, n: int, carried: dict[int, int], constant=(), name=None):
    """:func:`chain` compiled as a C loop over ``step``'s generated code (module
    docstring), cached like :func:`compiled`; where no C compiler works, the warning and
    :func:`chain` itself."""
    name = name or f"{step.name()}_chain"
    _check_chain(step, n, carried, constant)
    if name == step.name():
        raise ValueError(f"name = {name!r}: the chain needs a name other than its step's")

    def fallback() -> ca.Function:  # made only where it is needed
        return chain(step, n, carried, constant, name)

    try:
        source = _generated(step) + _chain_driver(step, n, carried, constant, name)
    except OSError as exc:  # no room for the generated file (a full temporary folder)
        return _fallback(fallback, f"cannot write the generated C code ({exc.strerror or exc})")
    return _compiled_source(name, source, fallback=fallback)


def _check_chain(step: ca.Function, n: int, carried: dict[int, int], constant) -> None:
    if not (isinstance(n, numbers.Integral) and n >= 1):
        raise ValueError(f"n = {n!r}: the number of steps must be a whole number >= 1")
    for i, j in carried.items():
        if step.sparsity_in(i) != step.sparsity_out(j):
            raise ValueError(
                f"carried input {i} ({step.name_in(i)}) and output {j} ({step.name_out(j)}) "
                "differ in shape"
            )
    for i in constant:
        if i in carried:
            raise ValueError(f"input {i} ({step.name_in(i)}) is both carried and constant")
    for sp in [*(step.sparsity_in(i) for i in range(step.n_in()))] + [
        step.sparsity_out(j) for j in range(step.n_out())
    ]:
        if not sp.is_dense():
            raise ValueError(f"{step.name()}: chain() needs dense inputs and outputs")


def _chain_driver(step, n: int, carried: dict[int, int], constant, name: str) -> str:
    """C source of the chain ``name``: the loop and the external-function interface."""
    n_in, n_out = step.n_in(), step.n_out()
    offsets, n_carry = {}, 0  # where each carried output lives in a ping-pong buffer
    for j in sorted(carried.values()):
        offsets[j] = n_carry
        n_carry += step.nnz_out(j)
    carried_by_out = {j: i for i, j in carried.items()}
    lines = [
        "",
        f"/* {name}: {step.name()} repeated {n} times (cabctl.sim.codegen.compiled_chain) */",
        f"CASADI_SYMBOL_EXPORT int {name}(const casadi_real** arg, casadi_real** res, "
        "casadi_int* iw, casadi_real* w, int mem) {",
        f"  const casadi_real** a = arg + {n_in};",
        f"  casadi_real** r = res + {n_out};",
        "  casadi_real* carry[2];",
        "  casadi_real* next;",
        "  const casadi_real* prev;",
        "  casadi_int k, i;",
        f"  carry[0] = w + {step.sz_w()};",
        f"  carry[1] = carry[0] + {n_carry};",
        f"  for (k = 0; k < {n}; ++k) {{",
        "    next = carry[k & 1];",
        "    prev = carry[(k + 1) & 1];",
    ]
    for i in range(n_in):
        if i in carried:
            lines.append(f"    a[{i}] = k ? prev + {offsets[carried[i]]} : arg[{i}];")
        elif i in constant:
            lines.append(f"    a[{i}] = arg[{i}];")
        else:
            lines.append(f"    a[{i}] = arg[{i}] ? arg[{i}] + k * {step.nnz_in(i)} : 0;")
    for j in range(n_out):
        if j in carried_by_out:
            lines.append(f"    r[{j}] = next + {offsets[j]};")
        else:
            lines.append(f"    r[{j}] = res[{j}] ? res[{j}] + k * {step.nnz_out(j)} : 0;")
    lines += [f"    if ({step.name()}(a, r, iw, w, 0)) return 1;", "  }"]
    for j in sorted(carried_by_out):
        lines += [
            f"  if (res[{j}]) for (i = 0; i < {step.nnz_out(j)}; ++i) "
            f"res[{j}][i] = carry[{(n - 1) % 2}][{offsets[j]} + i];",
        ]
    lines += ["  (void) mem;", "  return 0;", "}", ""]

    def shape(i, out):
        rows, cols = step.size_out(i) if out else step.size_in(i)
        per_step = (i not in carried_by_out) if out else (i not in carried and i not in constant)
        return rows, cols * n if per_step else cols

    sizes = (
        n_in + step.sz_arg(),
        n_out + step.sz_res(),
        step.sz_iw(),
        step.sz_w() + 2 * n_carry,
    )
    return "\n".join(lines) + "\n" + step_interface(name, step, shape, sizes)


def step_interface(name: str, step: ca.Function, shape, sizes) -> str:
    """:func:`external_interface` of a chained ``step``: its inputs' and outputs' names,
    their shapes ``shape(index, is_output)`` in the chained function, and ``sizes``."""
    return external_interface(
        name,
        [step.name_in(i) for i in range(step.n_in())],
        [step.name_out(j) for j in range(step.n_out())],
        [shape(i, False) for i in range(step.n_in())],
        [shape(j, True) for j in range(step.n_out())],
        sizes,
    )


def external_interface(name: str, names_in, names_out, shapes_in, shapes_out, sizes) -> str:
    """C source of what ``casadi.external`` asks of a hand-written function ``name``:
    names, dense sparsities ``(rows, cols)`` of its inputs and outputs, and the work
    sizes ``(arg, res, iw, w)`` it needs (counts of pointers, integers, reals)."""
    n_in, n_out = len(names_in), len(names_out)
    lines = []
    for kind, shapes in (("in", shapes_in), ("out", shapes_out)):
        for i, (rows, cols) in enumerate(shapes):
            lines.append(f"static const casadi_int {name}_s{kind}{i}[3] = {{{rows}, {cols}, 1}};")
    cases_in = " ".join(f'case {i}: return "{n}";' for i, n in enumerate(names_in))
    cases_out = " ".join(f'case {j}: return "{n}";' for j, n in enumerate(names_out))
    sp_in = " ".join(f"case {i}: return {name}_sin{i};" for i in range(n_in))
    sp_out = " ".join(f"case {j}: return {name}_sout{j};" for j in range(n_out))
    export = "CASADI_SYMBOL_EXPORT"
    lines += [
        f"{export} int {name}_checkout(void) {{ return 0; }}",
        f"{export} void {name}_release(int mem) {{ (void) mem; }}",
        f"{export} void {name}_incref(void) {{}}",
        f"{export} void {name}_decref(void) {{}}",
        f"{export} casadi_int {name}_n_in(void) {{ return {n_in}; }}",
        f"{export} casadi_int {name}_n_out(void) {{ return {n_out}; }}",
        f"{export} casadi_real {name}_default_in(casadi_int i) {{ (void) i; return 0; }}",
        f"{export} const char* {name}_name_in(casadi_int i) {{",
        f"  switch (i) {{ {cases_in} default: return 0; }}",
        "}",
        f"{export} const char* {name}_name_out(casadi_int i) {{",
        f"  switch (i) {{ {cases_out} default: return 0; }}",
        "}",
        f"{export} const casadi_int* {name}_sparsity_in(casadi_int i) {{",
        f"  switch (i) {{ {sp_in} default: return 0; }}",
        "}",
        f"{export} const casadi_int* {name}_sparsity_out(casadi_int i) {{",
        f"  switch (i) {{ {sp_out} default: return 0; }}",
        "}",
        f"{export} int {name}_work(casadi_int* sz_arg, casadi_int* sz_res, "
        "casadi_int* sz_iw, casadi_int* sz_w) {",
        f"  if (sz_arg) *sz_arg = {sizes[0]};",
        f"  if (sz_res) *sz_res = {sizes[1]};",
        f"  if (sz_iw) *sz_iw = {sizes[2]};",
        f"  if (sz_w) *sz_w = {sizes[3]};",
        "  return 0;",
        "}",
        f"{export} int {name}_work_bytes(casadi_int* sz_arg, casadi_int* sz_res, "
        "casadi_int* sz_iw, casadi_int* sz_w) {",
        f"  if (sz_arg) *sz_arg = {sizes[0]} * sizeof(const casadi_real*);",
        f"  if (sz_res) *sz_res = {sizes[1]} * sizeof(casadi_real*);",
        f"  if (sz_iw) *sz_iw = {sizes[2]} * sizeof(casadi_int);",
        f"  if (sz_w) *sz_w = {sizes[3]} * sizeof(casadi_real);",
        "  return 0;",
        "}",
        "",
    ]
    return "\n".join(lines)


def _generated(f: ca.Function) -> str:
    """C source of ``f`` from CasADi's code generator."""
    with tempfile.TemporaryDirectory(prefix="cabctl-cg-") as tmp:
        gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
        gen.add(f)
        gen.generate(tmp + os.sep)
        return Path(tmp, f"{f.name()}.c").read_text()


def _compiled_source(name: str, source: str, fallback) -> ca.Function:
    """The external function ``name`` of the C ``source``, compiled and cached
    (:mod:`cabctl.sim.library_cache`); else the one warning and ``fallback`` (a function,
    or a callable that makes one)."""
    cc = c_compiler()
    if cc is None:
        return _fallback(fallback, "no C compiler found")
    try:
        cache_dir()
    except OSError as exc:
        return _fallback(fallback, f"no folder for compiled libraries ({exc})")
    errors = []
    for flags in (CFLAGS, PORTABLE_CFLAGS):
        function, error = load_library(name, source, cc, flags)
        if function is not None:
            return function
        errors.append(error)
    return _fallback(fallback, errors[-1][:300])


def _fallback(f, why: str) -> ca.Function:
    """The one warning, and ``f`` (made first, if it is a maker of the function)."""
    global _warned
    if not _warned:
        warnings.warn(
            f"cabctl: {why}; simulating with CasADi's virtual machine (slower)",
            RuntimeWarning,
            stacklevel=3,
        )
        _warned = True
    return f if isinstance(f, ca.Function) else f()
