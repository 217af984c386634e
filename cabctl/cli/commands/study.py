"""``cabctl study NAME [--quick]``: one of the repository's studies (``studies/NAME.py``),
its figures and JSON summary in ``--out``.

A study is a script of the repository's ``studies/`` folder with ``main(argv)`` taking
``--out DIR`` and ``--quick``; it writes its figures and a JSON summary to ``DIR`` and
returns the summary. The command runs it in this process with ``--out`` a temporary folder
of the output transaction, so ``--out`` receives every file the study wrote, or none.
"""

from __future__ import annotations

import contextlib
import difflib
import importlib.util
import io
import sys
from pathlib import Path

from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output

__all__ = ["STUDIES_FOLDER", "cmd_study", "study_names"]

#: The repository's studies, beside the package.
STUDIES_FOLDER = Path(__file__).resolve().parents[3] / "studies"


def study_names() -> list[str]:
    """The studies of :data:`STUDIES_FOLDER`, by name."""
    if not STUDIES_FOLDER.is_dir():
        return []
    return sorted(p.stem for p in STUDIES_FOLDER.glob("*.py") if not p.stem.startswith("_"))


def _load(name: str):
    names = study_names()
    if not names:
        raise UsageError(
            f"study {name!r}: no studies/ folder beside the package ({STUDIES_FOLDER}); the "
            "studies come with a clone of the repository"
        )
    if name not in names:
        close = difflib.get_close_matches(name, names, n=1, cutoff=0.5)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise UsageError(f"study {name!r}: unknown{hint} (known: {', '.join(names)})")
    path = STUDIES_FOLDER / f"{name}.py"
    spec = importlib.util.spec_from_file_location(f"cabctl_study_{name}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # as a script's: its dataclasses look their module up
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[spec.name]
        raise
    return module


def cmd_study(args, out: Output) -> tuple[dict, str]:
    """``cabctl study NAME``: the study's JSON summary; its files in ``--out``."""
    if args.list:
        given = [
            o for o, set_ in (("NAME", args.name is not None), ("--quick", args.quick)) if set_
        ]
        if given:
            raise UsageError(f"--list lists the studies: {' and '.join(given)} would do nothing")
        names = study_names()
        return {"studies": names}, "\n".join(names)
    if args.name is None:
        raise UsageError("give a study NAME (cabctl study --list names them)")
    module = _load(args.name)
    stage = out.path(f"study-{args.name}")
    argv = ["--out", str(stage)] + (["--quick"] if args.quick else [])
    printed = io.StringIO()
    try:
        with contextlib.redirect_stdout(printed):
            summary = module.main(argv)
    finally:
        sys.modules.pop(f"cabctl_study_{args.name}", None)
    skipped = []
    for path in sorted(stage.iterdir()) if stage.is_dir() else []:
        if path.is_file():
            out.files[path.name] = path
        else:
            skipped.append(path.name)
    doc = {
        "study": args.name,
        "quick": bool(args.quick),
        "files": sorted(out.files),
        "summary": summary,
    }
    lines = [printed.getvalue().rstrip()]
    if skipped:
        lines.append(f"(working folders not copied to --out: {', '.join(skipped)})")
    return doc, "\n".join(line for line in lines if line)
