"""Hydra search-path plugin: config directories named in HEXDESIGN_CONFIG_PATH (':'-separated) are
searched after hexdesign's own conf/, so a lab keeps its tasks, designs and presets in its own
repository (`HEXDESIGN_CONFIG_PATH=~/lab/conf hexdesign-evaluate task=my_task`)."""


import os

from hydra.core.config_search_path import ConfigSearchPath
from hydra.plugins.search_path_plugin import SearchPathPlugin


class HexdesignSearchPathPlugin(SearchPathPlugin):
    def manipulate_search_path(self, search_path: ConfigSearchPath) -> None:
        for i, path in enumerate(p for p in os.environ.get("HEXDESIGN_CONFIG_PATH", "").split(":") if p):
            search_path.append(provider=f"hexdesign-user-{i}", path=f"file://{os.path.abspath(os.path.expanduser(path))}")
