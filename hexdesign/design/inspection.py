"""`hexdesign-inspect`'s core: build one airframe, report its geometry and capabilities, draw it."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from hexdesign.design.build import BuiltAirframe, build_airframe
from hexdesign.design.describe import describe_layout
from hexdesign.design.feasibility import allocation_rank, axis_envelope, is_hover_feasible, thrust_to_weight
from hexdesign.design.hover_diagnosis import hover_reasons
from hexdesign.files import write_summary


@dataclass
class Inspection:
    summary: dict  # what summary.json holds
    built: BuiltAirframe
    files: list[Path]


def airframe_summary(cfg, built: BuiltAirframe) -> dict:
    """Geometry, mass properties and capabilities of a built airframe; cfg is an InspectConfig."""
    af = built.airframe
    return {
        "design": cfg.design.name,
        "xi": None if cfg.design.xi is None else list(cfg.design.xi),
        "motors": af.layout.to_json(),
        "thrust_directions": describe_layout(af.layout),  # the motor axes in words
        "repair": built.repair.to_json(),
        "arm_lengths_m": built.arm_lengths.tolist(),
        "mass_kg": af.mass,
        "com_m": af.com.tolist(),
        "inertia_kgm2": af.inertia.tolist(),
        "hover_feasible": is_hover_feasible(af),
        "hover_infeasible_because": hover_reasons(af),  # empty when it hovers
        "allocation_rank": allocation_rank(af),
        "thrust_to_weight": thrust_to_weight(af),
        "accel_envelope_mps2": axis_envelope(af),
    }


def inspect_airframe(cfg, out: Path) -> Inspection:
    """Build cfg.design (an InspectConfig), write summary.json, render.png and envelope.png into out."""
    from hexdesign.viz.airframe import plot_envelopes, render_airframe

    built = build_airframe(cfg.design, cfg.airframe, repair_seed=cfg.repair_seed)
    summary = airframe_summary(cfg, built)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = [render_airframe(built.airframe, cfg.airframe.cage_size_m, cfg.airframe.propeller_radius_m, out / "render.png"),
             plot_envelopes({summary["design"]: built.airframe}, out / "envelope.png", cfg.envelope_directions)]
    files.insert(0, write_summary(out, summary))  # last: a summary.json says the figures are there
    return Inspection(summary, built, files)
