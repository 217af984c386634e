"""``cabctl params``: the effective cab parameters, or an annotated template."""

from __future__ import annotations

from cabctl.cab.params import CabParams
from cabctl.cli.errors import UsageError
from cabctl.cli.output import Output

__all__ = ["cmd_params"]


def cmd_params(args, out: Output) -> tuple[dict, str]:
    """``cabctl params``: the parameters with their static loads and stiffness, or the
    template; writes ``params.toml``."""
    if args.template:
        if args.params:
            raise UsageError(
                f"--template and --params {args.params!r}: the template is the default cab; "
                "give one or the other"
            )
        text = CabParams.default().to_toml()
        doc = {"template": text}
        out.text("params.toml", text)
        return doc, text.rstrip("\n")
    # shown as it is: a cab that cannot stand is not refused here (see load_params)
    params = CabParams.from_toml(args.params) if args.params else CabParams.default()
    doc = {
        "params": params.to_mapping(),
        "derived": {
            "static_loads_n": params.static_loads,
            "static_bushing_loads_n": params.static_bushing_loads,
            "vertical_stiffness_n_m": params.vertical_stiffness,
        },
    }
    text = params.to_toml()
    loads = ", ".join(f"{f:.0f}" for f in params.static_loads)
    stiff = ", ".join(f"{c / 1e3:.2f}" for c in params.vertical_stiffness)
    text += (
        f"\n# derived: static loads [N] = {loads}\n# derived: tangent stiffness [kN/m] = {stiff}"
    )
    if params.static_bushing_loads.any():
        shear = ", ".join(f"({bx:.0f}, {by:.0f})" for bx, by in params.static_bushing_loads)
        text += f"\n# derived: static bushing shear X, Y [N] = {shear}"
    out.text("params.toml", params.to_toml())
    return doc, text
