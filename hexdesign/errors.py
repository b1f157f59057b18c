"""Errors a user can act on: each names the offending config field and value."""


class ConfigError(ValueError):
    """Bad user input. The message starts with the dotted config field it concerns."""

    def __init__(self, field: str, message: str):
        self.field, self.problem = field, message
        super().__init__(f"{field}: {message}")


class MissingSettingError(ConfigError):
    """A field marked ??? that the command line did not give (play's policy, export's run): a refusal for a run,
    none for a --help page."""


class RunFailedError(RuntimeError):
    """A valid run that failed on its own terms (the apps: one line, exit code 1, no result files)."""


class NonFiniteError(RunFailedError):
    """An evaluation whose states, losses or weights went NaN or infinite: a failure, never a score."""


class RepairFailedError(RunFailedError):
    """A layout the collision repair could not make collision-free (e.g. propellers too large for the arms)."""


class WriteFailedError(OSError):
    """A file the machine would not let us write whole: a full disk, a file size limit (`ulimit -f`), a folder made
    read-only, immutable or removed meanwhile. Not a failure of the run's own: the apps end in one line naming the
    file (exit code 1), and what could not be written is not left half-written."""

    def __init__(self, path, cause: OSError):
        super().__init__(cause.errno, cause.strerror or str(cause))
        self.path = str(path)

    def __str__(self) -> str:
        return f"could not write {self.path}: {self.strerror}"
