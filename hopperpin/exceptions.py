"""The errors hopperpin raises.

Every error derives from :class:`HopperpinError` and also from the standard
exception a caller would expect (``ValueError`` for bad input, ``RuntimeError``
for a run that went wrong), so ``except ValueError`` keeps working.
"""

from __future__ import annotations

from typing import Any


class HopperpinError(Exception):
    """Base class of every error raised by hopperpin."""


class ParameterError(HopperpinError, ValueError):
    """A parameter has a bad type or value.

    Attributes:
        field: Name of the offending field (dotted for nested ones).
        value: The offending value.
    """

    def __init__(self, message: str, *, field: str | None = None, value: Any = None) -> None:
        super().__init__(message)
        self.field = field
        self.value = value


class ConfigError(ParameterError):
    """A configuration file is unreadable or holds a bad field.

    Attributes:
        path: The configuration file.
    """

    def __init__(
        self, message: str, *, path: str | None = None, field: str | None = None, value: Any = None
    ) -> None:
        super().__init__(message, field=field, value=value)
        self.path = path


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
    """An optional package (matplotlib, meshcat, mujoco, ...) is not installed."""

    def __init__(self, package: str, extra: str) -> None:
        super().__init__(
            f"this feature needs the optional package {package!r}; "
            f"install it with: pip install 'hopperpin[{extra}]'"
        )
        self.package = package
        self.extra = extra
