"""The documentation runs: every fenced code block of README.md and docs/*.md.

- ``python`` blocks: each page's blocks run in order in one fresh namespace, in a temporary
  working directory (so ``savefig("bode.png")`` writes there);
- ``toml`` blocks: each must parse; one right after ``<!-- file: NAME -->`` is also written
  to ``NAME`` in that directory before the blocks that follow it run;
- ``sh`` blocks: every ``cabctl ...`` line must parse with the real argument parser; on the
  command-line page, the lines of the fast commands run as a user would type them, through
  a shell, and must exit with status 0.

A block right after ``<!-- no-test: REASON -->`` is not run; a page may have at most
:data:`MAX_SKIPS` of them. Also checked: the README's length, and that every relative link
and image of the pages points at a file (and heading) that exists.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
import tomllib
import types
from dataclasses import dataclass
from pathlib import Path

import pytest

from cabctl.cli.app import build_parser
from cabctl.core.errors import ParameterError
from controllers import check_law

ROOT = Path(__file__).parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
COMMAND_LINE_PAGE = ROOT / "docs" / "command-line.md"
LAW_PAGE = ROOT / "docs" / "control-laws.md"

#: Most blocks a page may mark ``no-test``.
MAX_SKIPS = 1
#: Most lines of the README.
README_LINES = 250
#: Commands the command-line page's examples run (the others are parsed only: they simulate
#: for seconds to minutes).
FAST_COMMANDS = ("params", "modes", "ratios", "bode", "poles", "locus", "laws", "cache")

_FENCE = re.compile(r"^```(\w*)[^\n]*\n(.*?)^```[ \t]*$", re.M | re.S)
_MARK = re.compile(r"<!--\s*(no-test|file):\s*(.*?)\s*-->\s*$")


@dataclass(frozen=True)
class Block:
    """One fenced code block of a page."""

    page: Path
    line: int  # of the opening fence, 1-based
    language: str
    source: str
    mark: tuple[str, str] | None  # ("no-test", reason) or ("file", name)

    @property
    def where(self) -> str:
        return f"{self.page.relative_to(ROOT)}:{self.line}"


def blocks(page: Path) -> list[Block]:
    """The fenced code blocks of ``page``, in order, each with the mark right before it."""
    text = page.read_text(encoding="utf-8")
    found = []
    for match in _FENCE.finditer(text):
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        mark = _MARK.search(before)
        found.append(
            Block(
                page=page,
                line=text.count("\n", 0, match.start()) + 1,
                language=match.group(1).lower(),
                source=match.group(2),
                mark=(mark.group(1), mark.group(2)) if mark else None,
            )
        )
    return found


def _skipped(block: Block) -> bool:
    return block.mark is not None and block.mark[0] == "no-test"


def _page_id(page: Path) -> str:
    return str(page.relative_to(ROOT))


@pytest.fixture
def in_tmp(tmp_path, monkeypatch):
    """A temporary working directory, non-interactive figures, figures closed after."""
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(tmp_path)
    yield tmp_path
    import matplotlib.pyplot as plt

    plt.close("all")


def run_page(page: Path) -> dict:
    """Run the page's python blocks in order in one fresh namespace (writing its marked
    files first); return the namespace.

    The namespace is a module's, registered while the page runs, as a script's would be
    (dataclasses look their module up).
    """
    module = types.ModuleType(f"docs_{page.stem.replace('-', '_').lower()}")
    sys.modules[module.__name__] = module
    try:
        for block in blocks(page):
            if _skipped(block):
                continue
            if block.mark is not None and block.mark[0] == "file":
                Path(block.mark[1]).write_text(block.source, encoding="utf-8")
            if block.language == "python":
                exec(compile(block.source, block.where, "exec"), module.__dict__)
    finally:
        del sys.modules[module.__name__]
    return module.__dict__


def exec_source(source: str, where: str) -> dict:
    """Run ``source`` as a fresh module; return its namespace."""
    module = types.ModuleType("docs_example")
    sys.modules[module.__name__] = module
    try:
        exec(compile(source, where, "exec"), module.__dict__)
    finally:
        del sys.modules[module.__name__]
    return module.__dict__


# ----------------------------------------------------------------------------- the pages
#: Pages whose examples simulate for seconds: in the whole suite, not the fast tier.
SLOW_PAGES = (
    "README.md",
    "control-laws.md",
    "design-studies.md",
    "design-workflow.md",
    "linear-analysis.md",
    "simulation.md",
    "stability.md",
)


@pytest.mark.parametrize(
    "page",
    [pytest.param(p, marks=pytest.mark.slow) if p.name in SLOW_PAGES else p for p in PAGES],
    ids=_page_id,
)
def test_the_python_blocks_of_the_page_run(page, in_tmp):
    run_page(page)


@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_a_page_marks_few_blocks_not_to_run(page):
    skipped = [b for b in blocks(page) if _skipped(b)]
    for block in skipped:
        assert block.mark[1], f"{block.where}: a no-test mark must say why"
    assert len(skipped) <= MAX_SKIPS, [b.where for b in skipped]


@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_the_toml_blocks_of_the_page_parse(page):
    for block in blocks(page):
        if block.language == "toml":
            try:
                tomllib.loads(block.source)
            except tomllib.TOMLDecodeError as exc:
                pytest.fail(f"{block.where}: {exc}")


def cabctl_lines(block: Block) -> list[str]:
    """The ``cabctl ...`` command lines of a shell block (continuation lines joined)."""
    text = block.source.replace("\\\n", " ")
    return [line.strip() for line in text.splitlines() if line.strip().startswith("cabctl ")]


def _argv(line: str) -> list[str]:
    """The arguments of a command line, without the comment and any redirection."""
    words = shlex.split(line, comments=True)
    for i, word in enumerate(words):
        if word in (">", ">>", "|", "2>", "&&", ";"):
            return words[1:i]
    return words[1:]


@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_every_command_line_of_the_page_parses(page):
    parser = build_parser()
    for block in blocks(page):
        if block.language not in ("sh", "bash", "console"):
            continue
        for line in cabctl_lines(block):
            try:
                parser.parse_args(_argv(line))
            except (SystemExit, ParameterError) as exc:  # argparse exits on bad arguments
                pytest.fail(f"{block.where}: {line!r} does not parse: {exc!r}")


@pytest.mark.slow
def test_the_fast_commands_of_the_command_line_page_run(in_tmp):
    """Run as typed (through a shell, in order), with a private cache: ``cabctl cache
    --clear`` empties that one."""
    bin_dir = str(Path(sys.executable).parent)
    env = {
        **os.environ,
        "PATH": bin_dir + os.pathsep + os.environ.get("PATH", ""),
        "MPLBACKEND": "Agg",
        "CABCTL_CACHE": str(in_tmp / "cache"),
    }
    ran = []
    for block in blocks(COMMAND_LINE_PAGE):
        if block.language != "sh" or _skipped(block):
            continue
        for line in cabctl_lines(block):
            if _argv(line)[0] not in FAST_COMMANDS:
                continue
            done = subprocess.run(
                line, shell=True, env=env, capture_output=True, text=True, timeout=120
            )
            assert done.returncode == 0, f"{block.where}: {line!r}: {done.stderr}"
            ran.append(line)
    assert len(ran) >= 5, ran


# ------------------------------------------------------------------- the law example
def law_block(page: Path) -> Block:
    """The block of ``page`` that defines the example law ``RollRateDamping``."""
    found = [b for b in blocks(page) if "class RollRateDamping(ControlLaw)" in b.source]
    assert len(found) == 1, f"{page}: one block must define RollRateDamping"
    return found[0]


def test_the_readme_shows_the_law_of_the_control_laws_page():
    """The README's own law is the worked example of the control-laws page, verbatim."""
    assert law_block(README).source == law_block(LAW_PAGE).source


def test_the_example_law_runs_and_conforms(in_tmp):
    from cabctl import CabParams, simulate

    cab = CabParams.default()
    block = law_block(LAW_PAGE)
    namespace = exec_source(block.source, block.where)
    law = namespace["RollRateDamping"]()
    report = check_law(law, cab)
    assert report.checked_fields == ("gain",)
    r = simulate(cab, None, law=law, t_end=1.0, x0={"theta": 0.02})
    # k_z = k_min + gain |omega_x|, clipped to the range, after the valve lag
    assert r.k_z.max() > cab.damping_min.max() and r.k_z.min() >= cab.damping_min.min()
    roll_rate = r.x[::5, 9]  # omega_x, sampled at the control steps
    assert abs(r.signals["roll_rate"][::5][1:-1] - roll_rate[1:-1]).max() < 1e-12
    stiffer = namespace["RollRateDamping"](gain=4 * law.gain)
    assert stiffer.structure_key() == law.structure_key()  # no recompilation for a new gain


#: The control-laws page's table: a change to the example law, and the message check_law
#: gives.
LAW_MISTAKES = {
    "reads self.gain": (
        ('parameters["gain"] * ca.fabs', "self.gain * ca.fabs"),
        "roll-rate damping (RollRateDamping).symbolic_step reads the numeric field 'gain' "
        "from self: it would be compiled in as a constant and shared by every law of the "
        "same structure; read parameters['gain'] instead",
    ),
    "leaves gain out": (
        (
            '{"gain": self.gain, "k_min": params.damping_min}',
            '{"gain": 2e5, "k_min": params.damping_min}',
        ),
        "the numeric field 'gain' does not reach parameters(): two laws that differ in 'gain' "
        "get the same parameter vector",
    ),
}


@pytest.mark.parametrize("case", LAW_MISTAKES)
def test_the_law_mistakes_give_the_messages_the_page_shows(case):
    from cabctl import CabParams

    (old, new), message = LAW_MISTAKES[case]
    source = law_block(LAW_PAGE).source
    assert old in source
    namespace = exec_source(source.replace(old, new), LAW_PAGE.name)
    with pytest.raises(TypeError) as info:
        check_law(namespace["RollRateDamping"](), CabParams.default())
    assert message in str(info.value)
    page = LAW_PAGE.read_text(encoding="utf-8")
    assert message.split(": ", 1)[-1][:60] in page.replace("`", "")


# ------------------------------------------------------------------ length and links
def test_the_readme_is_short():
    lines = README.read_text(encoding="utf-8").count("\n")
    assert lines <= README_LINES, lines


def _anchors(page: Path) -> set[str]:
    """GitHub's heading anchors of a page."""
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    anchors = set()
    for heading in re.findall(r"^#{1,6} +(.+?) *$", text, re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.replace("`", "").lower()).replace(" ", "-")
        anchors.add(slug)
    return anchors


@pytest.mark.parametrize("page", PAGES, ids=_page_id)
def test_the_links_of_the_page_resolve(page):
    text = _FENCE.sub("", page.read_text(encoding="utf-8"))
    for target in re.findall(r"\]\(([^)\s]+)\)", text):
        if re.match(r"[a-z]+://", target):
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        assert dest.exists(), f"{_page_id(page)}: {target} does not exist"
        if anchor and dest.suffix == ".md":
            assert anchor in _anchors(dest), f"{_page_id(page)}: no heading for {target}"


def test_the_readme_maps_every_docs_page():
    text = README.read_text(encoding="utf-8")
    for page in PAGES[1:]:
        assert f"(docs/{page.name})" in text, page.name
