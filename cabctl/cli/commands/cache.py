"""``cabctl cache``: the compiled-library cache, and clearing it."""

from __future__ import annotations

from cabctl.cli.document import dumps
from cabctl.cli.output import Output
from cabctl.sim.library_cache import cache_info, clear_cache

__all__ = ["cmd_cache"]


def cmd_cache(args, out: Output) -> tuple[dict, str]:
    """``cabctl cache``: the cache's folder, entries and size (after ``--clear``); writes
    ``cache.json``."""
    cleared = clear_cache() if args.clear else None
    info = cache_info()
    doc = {**info, "cleared": cleared}
    out.text("cache.json", dumps(doc))
    source = "CABCTL_CACHE" if info["configured_by"] == "CABCTL_CACHE" else "default"
    lines = [f"cache folder   {info['folder']} ({source})"]
    if not info["usable"] and info["readable"]:
        lines.append(
            f"  read-only: {info['problem']}; its libraries are loaded, new ones are built "
            "in a temporary folder each run"
        )
    elif not info["usable"]:
        lines.append(f"  not usable: {info['problem']}; runs use a temporary folder each")
    lines += [
        f"entries        {info['entries']} compiled libraries, {info['size_mb']:.2f} MB",
        f"cap            {info['cap_mb']:g} MB (CABCTL_CACHE_MAX_MB), least recently "
        "loaded pruned first",
        f"temporaries    {info['temporaries']} (unfinished builds)",
    ]
    if cleared is not None:
        line = (
            f"cleared        {cleared['entries']} libraries ({cleared['size_mb']:.2f} MB), "
            f"{cleared['temporaries']} temporaries"
        )
        if cleared["busy"]:
            line += f"; {cleared['busy']} left, being built by another process"
        lines.append(line)
    return doc, "\n".join(lines)
