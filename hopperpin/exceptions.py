"""The errors hopperpin raises.

Every error derives from :class:`HopperpinError` and also from the standard
exception a caller would expect (``ValueError`` for bad input, ``RuntimeError``
for a run that went wrong), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

import difflib
import json
import math
import numbers
import re
from collections.abc import Iterable, Sequence
from decimal import Decimal
from typing import Any


class HopperpinError(Exception):
    """Base class of every error raised by hopperpin."""


class ParameterError(HopperpinError, ValueError):
    """A parameter has a bad type or value.

    Attributes:
        field: Name of the offending field (dotted for nested ones).
        value: The offending value.
        reason: What is wrong, without the field and the value (for example
            ``"must be >= 0.0 [N/m]"``), so that a caller can name the field its
            own way; ``None`` if the error did not say.
    """

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        value: Any = None,
        reason: str | None = None,
    ) -> None:
        super().__init__(message)
        self.field = field
        self.value = value
        self.reason = reason


class ConfigError(ParameterError):
    """A configuration file is unreadable or holds a bad field.

    Attributes:
        path: The configuration file.
    """

    def __init__(
        self,
        message: str,
        *,
        path: str | None = None,
        field: str | None = None,
        value: Any = None,
        reason: str | None = None,
    ) -> None:
        super().__init__(message, field=field, value=value, reason=reason)
        self.path = path


class StiffnessWarning(UserWarning):
    """The physics step is too large for the stiffest contact mode.

    Issued by :func:`hopperpin.run.step_size.check_step_size`; the message gives
    the largest step that keeps the rule.
    """


class ModelError(HopperpinError, ValueError):
    """The robot description cannot be loaded or is not the planar hopper."""


class FrameNotFound(ModelError, KeyError):
    """A frame the hopper needs is missing from the model.

    Attributes:
        frame: The missing frame's name.
        available: The model's frames.
    """

    def __init__(self, frame: str, available: list[str], path: object = None) -> None:
        self.frame = frame
        self.available = available
        where = f"{path}: " if path is not None else ""
        super().__init__(
            f"{where}frame {frame!r} not found in the model"
            + did_you_mean(frame, available, what="frames")
        )

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class ResultsFormatError(HopperpinError, ValueError):
    """A results file is corrupted or of another format version."""


class EngineUnavailable(HopperpinError, ImportError):
    """The compiled engine cannot be loaded (not built, or built for another Pinocchio)."""


class MissingOptionalDependency(HopperpinError, ImportError):
    """A package a feature needs (mujoco, matplotlib, meshcat, ...) is not installed.

    The message says how to install it: ``pip install 'hopperpin[extra]'`` for
    an optional package, ``pip install package`` for one hopperpin itself
    depends on (an incomplete installation), as the installed package's
    metadata says.
    """

    def __init__(self, package: str, extra: str) -> None:
        if _is_core_dependency(package):
            message = (
                f"this feature needs {package!r}, which hopperpin depends on but which is not "
                f"installed; install it with: pip install {package}"
            )
        else:
            message = (
                f"this feature needs the optional package {package!r}; "
                f"install it with: pip install 'hopperpin[{extra}]'"
            )
        super().__init__(message)
        self.package = package
        self.extra = extra


def _is_core_dependency(package: str) -> bool:
    """True if the installed hopperpin lists ``package`` among its unconditional requirements."""
    from importlib import metadata

    try:
        requires = metadata.requires("hopperpin") or []
    except metadata.PackageNotFoundError:
        return False
    for requirement in requires:
        name, _, marker = requirement.partition(";")
        if "extra" in marker:
            continue
        if re.split(r"[\s<>=!~\[(]", name.strip(), maxsplit=1)[0].lower() == package.lower():
            return True
    return False


# --------------------------------------------------------------------------- message helpers
def format_value(value: Any, limit: int = 50) -> str:
    """A value as an error message shows it: as a TOML literal, long ones abbreviated.

    Booleans read ``true``/``false`` and strings are double-quoted, as in a
    configuration file or a ``--set`` option; tables read ``{...}``; numbers as
    :func:`format_number` writes them. Text longer than ``limit`` characters loses
    its middle (``[1.0, 2.0, ...0, 9.0]``), so that a message stays one short line.
    """
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, numbers.Real):
        text = format_number(value)
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(format_value(x, limit) for x in value) + "]"
    elif isinstance(value, dict):
        text = "{...}"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 20] + "..." + text[-10:]


def format_name(name: str, limit: int = 48) -> str:
    """A field or key name as a message shows it: one longer than ``limit`` (no field's name
    is) cut, so that a name from a file or an option cannot make the message long."""
    return name if len(name) <= limit else name[: limit - 3] + "..."


def type_name(value: Any) -> str:
    """``a boolean``, ``an integer``, ``a string``, ``an array``, ... for an error message."""
    names = {bool: "a boolean", int: "an integer", float: "a float", str: "a string"}
    for kind, name in names.items():
        if isinstance(value, kind):
            return name
    if isinstance(value, (list, tuple)):
        return "an array"
    if isinstance(value, dict):
        return "a table"
    return f"a {type(value).__name__}"


def did_you_mean(
    word: str,
    known: Iterable[str],
    *,
    what: str | None = None,
    shown: Sequence[str] | None = None,
) -> str:
    """``"; did you mean X?"`` if a known name is close to ``word``, and a short listing.

    Args:
        word: The unknown name.
        known: The names it may have meant.
        what: What the names are (``"fields of sim"``, ``"keys"``); if given, the names
            follow as `` (<what>: a, b, c)`` if they are few (:data:`LISTING_CHARS`); of
            many, only the suggestion, or without one the :data:`CLOSEST` closest to
            ``word``, so that the message stays one short line.
        shown: How each of ``known`` is listed (the same order; default: as is), e.g. a
            group's field names without the group.
    """
    names = list(known)
    close = difflib.get_close_matches(word, names, n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    if what is None or not names:
        return hint
    labels = dict(zip(names, shown if shown is not None else names, strict=True))
    every = ", ".join(labels.values())
    if len(every) <= LISTING_CHARS:
        return f"{hint} ({what}: {every})"
    if close:
        return hint
    nearest = difflib.get_close_matches(word, names, n=CLOSEST, cutoff=0.0)
    return f" ({what}, the closest of {len(names)}: {', '.join(labels[n] for n in nearest)})"


#: A listing of known names longer than this many characters is cut to the closest few.
LISTING_CHARS = 80
#: How many of the closest names a cut listing shows.
CLOSEST = 3


def format_number(value: float, digits: int | None = None) -> str:
    """A number as a message shows it, never hundreds of digits.

    An integer of more than 15 digits reads in engineering notation (``1.845e+19``, to
    ``digits`` or 4 significant digits); a float as ``repr`` gives it (``1e+300``: what the
    user wrote reads back), or to ``digits`` significant digits (for derived quantities:
    ``1e+304``).
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        value = int(value)
        if abs(value) < 10**15:
            return str(value)
        mantissa, _, exponent = f"{Decimal(value):.{(digits or 4) - 1}e}".partition("e")
        if "." in mantissa:
            mantissa = mantissa.rstrip("0").rstrip(".")
        return f"{mantissa}e{exponent}"
    value = float(value)
    if not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    return repr(value) if digits is None else f"{value:.{digits}g}"


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun, singular or plural as ``n`` asks: ``1 run``, ``2 runs``, ``0 runs``."""
    return f"{n:,} {noun if n == 1 else (plural or noun + 's')}"
