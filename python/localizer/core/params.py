"""Parameter dataclasses: one per model, each field documented with its units.

Every model of the filter owns a frozen dataclass of its parameters (Beluga's ``param_type``):
fields made with :func:`param` carry a one-line description, and :class:`Params` reads them from
and writes them to plain mappings (a section of a YAML file), converting and validating values.
A class states its own constraints in :meth:`Params.problems`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, ClassVar, TypeVar

from localizer.errors import LocalizerError

P = TypeVar("P", bound="Params")


def param(default: Any, doc: str) -> Any:
    """A dataclass field with its default and its one-line documentation (units included)."""
    return dataclasses.field(default=default, metadata={"doc": doc})


def convert(name: str, value: Any, default: Any) -> Any:
    """``value`` as the type of ``default`` (bool, int, float, str or a tuple of floats).

    Raises
    ------
    LocalizerError
        Naming ``name`` for a value of another type (a bool is not a number here, a float with a
        fraction is not an int, a float must be finite).
    """
    try:
        if isinstance(value, bool) != isinstance(default, bool):  # bool is an int in Python
            raise TypeError
        if isinstance(default, tuple):
            if isinstance(value, (str, bytes)) or len(value) != len(default):
                raise TypeError
            return tuple(convert(name, v, float(d)) for v, d in zip(value, default))
        if isinstance(default, bool) or isinstance(default, str):
            if type(value) is not type(default):
                raise TypeError
            return value
        if isinstance(default, int):
            if float(value) != int(value):
                raise TypeError
            return int(value)
        number = float(value)
        if not math.isfinite(number):
            raise TypeError
        return number
    except (TypeError, ValueError, OverflowError):
        raise LocalizerError(f"{name}: bad value {value!r}") from None


class Params:
    """Mixin of the parameter dataclasses: mapping in and out, documentation, validation.

    Subclasses are frozen dataclasses whose fields are made with :func:`param`; they override
    :meth:`problems` to state their constraints.
    """

    #: Section name in a configuration file (set by each subclass).
    section: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for message in self.problems():
            raise LocalizerError(f"bad {self.section or type(self).__name__} parameter: {message}")

    def problems(self) -> list[str]:
        """Messages for every constraint the values break (none: the parameters are valid)."""
        return []

    @classmethod
    def from_dict(cls: type[P], values: dict[str, Any], where: str = "") -> P:
        """Parameters from a mapping of field names to values; missing ones take the default.

        Raises
        ------
        LocalizerError
            Naming an unknown key or a value of the wrong type or out of range (prefixed by
            ``where``, e.g. the section name).
        """
        where = where or cls.section
        if not isinstance(values, dict):
            raise LocalizerError(f"{where}: expected a mapping of 'key: value' lines, got {values!r}")
        fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
        unknown = sorted(str(k) for k in set(values) - set(fields))
        if unknown:
            raise LocalizerError(f"{where}: unknown parameter(s) {', '.join(unknown)} (known: {', '.join(fields)})")
        converted = {name: convert(f"{where}.{name}", value, fields[name].default) for name, value in values.items()}
        return cls(**converted)

    def to_dict(self) -> dict[str, Any]:
        """The mapping :meth:`from_dict` reads (tuples as lists)."""
        return {
            f.name: list(v) if isinstance(v := getattr(self, f.name), tuple) else v
            for f in dataclasses.fields(self)  # type: ignore[arg-type]
        }

    @classmethod
    def documentation(cls) -> dict[str, str]:
        """One-line description of each parameter, by name."""
        return {f.name: f.metadata["doc"] for f in dataclasses.fields(cls)}  # type: ignore[arg-type]


def failed(*checks: tuple[bool, str]) -> list[str]:
    """The messages of the ``(ok, message)`` checks that do not hold, for :meth:`Params.problems`."""
    return [message for ok, message in checks if not ok]


def nonnegative(params: Params, *names: str) -> list[str]:
    """A problem for each named field below zero."""
    return [f"{name} must be >= 0" for name in names if getattr(params, name) < 0]
