"""hexdesign-report: one self-contained HTML page (and Markdown) of a comparison and its study."""

from __future__ import annotations

import hydra
from omegaconf import DictConfig

from hexdesign.apps.common import CONFIG_PATH, load_config, run_dir, user_errors_exit
from hexdesign.files import print_written


@hydra.main(version_base="1.3", config_path=CONFIG_PATH, config_name="report")
@user_errors_exit
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.studies.report_run import make_report
    page, _ = make_report(load_config(dcfg), run_dir())
    print_written(page.parent)


if __name__ == "__main__":
    main()
