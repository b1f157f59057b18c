"""How hexdesign's log records read on a console (Hydra's job log keeps the full format).

The library reports through `logging` (one logger per module); the apps' console shows hexdesign's own
INFO records as the plain sentences they are, and every other record (a warning, another library's
message) with its logger and level, so a reader can tell the two apart."""

from __future__ import annotations

import logging

OWN = ("hexdesign", "hydra_plugins.hexdesign_sweeper", "__main__")  # `python -m hexdesign.apps.x` logs as __main__


class ConsoleFormatter(logging.Formatter):
    def __init__(self) -> None:
        super().__init__("[%(name)s][%(levelname)s] - %(message)s")
        self._plain = logging.Formatter("%(message)s")

    def format(self, record: logging.LogRecord) -> str:
        own = any(record.name == n or record.name.startswith(n + ".") for n in OWN)
        return self._plain.format(record) if own and record.levelno == logging.INFO else super().format(record)
