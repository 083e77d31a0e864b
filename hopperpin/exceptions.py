"""The errors hopperpin raises.

Every error derives from :class:`HopperpinError` and also from the standard
exception a caller would expect (``ValueError`` for bad input, ``RuntimeError``
for a run that went wrong), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

import difflib
import json
import math
import re
from collections.abc import Iterable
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
    """

    def __init__(self, frame: str, available: list[str]) -> None:
        self.frame = frame
        self.available = available
        super().__init__(
            f"frame {frame!r} not found in the model; available frames: {', '.join(available)}"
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
def format_value(value: Any, limit: int = 80) -> str:
    """A value as an error message shows it: as a TOML literal, long ones abbreviated.

    Booleans read ``true``/``false`` and strings are double-quoted, as in a
    configuration file or a ``--set`` option; tables read ``{...}``.
    """
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, float) and not math.isfinite(value):
        text = "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    elif isinstance(value, str):
        text = json.dumps(value, ensure_ascii=False)
    elif isinstance(value, (list, tuple)):
        text = "[" + ", ".join(format_value(x, limit) for x in value) + "]"
    elif isinstance(value, dict):
        text = "{...}"
    else:
        text = repr(value)
    return text if len(text) <= limit else text[: limit - 20] + "..." + text[-10:]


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


def did_you_mean(word: str, known: Iterable[str], *, listing: str | None = None) -> str:
    """``"; did you mean X?"`` if a known name is close to ``word``, and an optional listing.

    Args:
        word: The unknown name.
        known: The names it may have meant.
        listing: Appended as `` (listing)`` (for example the known names); ``None``: nothing.
    """
    close = difflib.get_close_matches(word, list(known), n=1)
    hint = f"; did you mean {close[0]}?" if close else ""
    return hint + (f" ({listing})" if listing else "")


def counted(n: int, noun: str, plural: str | None = None) -> str:
    """``n`` and the noun, singular or plural as ``n`` asks: ``1 run``, ``2 runs``, ``0 runs``."""
    return f"{n:,} {noun if n == 1 else (plural or noun + 's')}"
