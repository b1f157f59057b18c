"""Named builders: what a config's `kind` (or `target`) chooses, looked up in one place.

Each kind of thing the library builds from a name (a study's objective, an optimizer stage's algorithm,
a benchmark target) has one `Registry`; the library registers its own entries where they are defined,
and a plugin adds one by registering under a new name (README, "Extending"). The validation of the
config field and the lookup that builds it use the same table, so a name is accepted exactly when it
can be built.
"""

from __future__ import annotations

from typing import Generic, TypeVar

from hexdesign.validation import one_of

T = TypeVar("T")


class Registry(Generic[T]):
    def __init__(self, what: str):
        self.what = what  # in words, for errors: "objective kind"
        self._entries: dict[str, T] = {}

    def register(self, name: str, entry: T | None = None):
        """`registry.register("name", entry)`, or `@registry.register("name")` on a class or function."""
        if entry is None:
            return lambda e: self.register(name, e)
        if name in self._entries and _definition(self._entries[name]) != _definition(entry):
            raise ValueError(f"{self.what} '{name}' is registered already ({self._entries[name]!r})")
        self._entries[name] = entry
        return entry

    def names(self) -> list[str]:
        return list(self._entries)

    def check(self, field: str, name: str) -> None:
        """Refuse a name nothing is registered under (ConfigError naming the field and the choices)."""
        one_of(field, name, self.names())

    def get(self, name: str, field: str = "kind") -> T:
        self.check(field, name)
        return self._entries[name]

    def __contains__(self, name: str) -> bool:
        return name in self._entries


def _definition(entry) -> str:
    """Where an entry (a class, a function, or an instance of a class) is defined. Hydra's plugin scan runs a
    plugin's modules once more, so the same definition may be registered twice: that is no conflict."""
    named = entry if hasattr(entry, "__qualname__") else type(entry)
    return f"{named.__module__}.{named.__qualname__}"
