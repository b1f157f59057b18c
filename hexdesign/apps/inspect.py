"""hexdesign-inspect: decode, repair and weigh one airframe; write summary.json, render.png, envelope.png."""

from __future__ import annotations

import logging

import hydra
from omegaconf import DictConfig

import hexdesign.config  # noqa: F401  (registers the schemas)
from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit, write_json
from hexdesign.apps.written import print_written
from hexdesign.design.build import build_airframe
from hexdesign.design.feasibility import allocation_rank, axis_envelope, is_hover_feasible, thrust_to_weight
from hexdesign.design.hover_diagnosis import hover_reasons
from hexdesign.viz.airframe import plot_envelopes, render_airframe

log = logging.getLogger(__name__)


def inspect_airframe(cfg) -> dict:
    """Plain-Python core of the app: cfg is an InspectConfig (dataclass) instance."""
    built = build_airframe(cfg.design, cfg.airframe, repair_seed=cfg.repair_seed)
    af = built.airframe
    return {
        "design": cfg.design.name,
        "xi": None if cfg.design.xi is None else list(cfg.design.xi),
        "motors": af.layout.to_json(),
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
    }, built


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="inspect")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    cfg = load_config(dcfg)
    summary, built = inspect_airframe(cfg)
    out = run_dir()
    write_json(out / "summary.json", summary)
    render_airframe(built.airframe, cfg.airframe.cage_size_m, cfg.airframe.propeller_radius_m, out / "render.png")
    plot_envelopes({summary["design"]: built.airframe}, out / "envelope.png", cfg.envelope_directions)
    env = summary["accel_envelope_mps2"]
    log.info(
        f"{summary['design']}: mass {summary['mass_kg']:.3f} kg, hover feasible {summary['hover_feasible']}, "
        f"envelope +x {env['+x']:.1f} +y {env['+y']:.1f} +z {env['+z']:.1f} m/s^2, repair changed {summary['repair']['changed']}"
    )
    for reason in summary["hover_infeasible_because"]:
        log.info(f"  not hover feasible: {reason}")
    print_written(out)


if __name__ == "__main__":
    main()
