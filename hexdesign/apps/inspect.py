"""hexdesign-inspect: decode, repair and weigh one airframe; write summary.json, render.png, envelope.png."""

from __future__ import annotations

import logging

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written

log = logging.getLogger(__name__)


@hexdesign_app("inspect")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.design.inspection import inspect_airframe
    s = inspect_airframe(load_config(dcfg), run_dir()).summary
    env = s["accel_envelope_mps2"]
    log.info(f"{s['design']}: mass {s['mass_kg']:.3f} kg, hover feasible {s['hover_feasible']}, "
          f"envelope +x {env['+x']:.1f} +y {env['+y']:.1f} +z {env['+z']:.1f} m/s^2, repair changed {s['repair']['changed']}")
    log.info(f"  {s['thrust_directions']}")
    for reason in s["hover_infeasible_because"]:
        log.info(f"  not hover feasible: {reason}")
    print_written(run_dir())


if __name__ == "__main__":
    main()
