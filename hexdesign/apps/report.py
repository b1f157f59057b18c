"""hexdesign-report: one self-contained HTML page (and Markdown) of a comparison and its study."""

from __future__ import annotations

from omegaconf import DictConfig

from hexdesign.apps.common import hexdesign_app, load_config, run_dir
from hexdesign.files import print_written


@hexdesign_app("report")
def main(dcfg: DictConfig) -> None:
    # the library's core, imported here: `--help` and a refused input need no torch
    from hexdesign.studies.report_run import make_report
    page, _ = make_report(load_config(dcfg), run_dir())
    print_written(page.parent)


if __name__ == "__main__":
    main()
