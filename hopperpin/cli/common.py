"""What the commands share: the parser, the exit codes, the error lines, the run options
(written once, :func:`add_run_options`), the run's configuration from them, the file checks,
the progress bar and the JSON files."""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
import textwrap
import warnings
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from hopperpin.exceptions import (
    ConfigError,
    HopperpinError,
    ParameterError,
    ResultsFormatError,
    StiffnessWarning,
    did_you_mean,
    format_value,
)
from hopperpin.params import INTEGRATORS, SimParams

#: Exit codes.
EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

#: The program's name, which leads every message.
PROG = "hopperpin"


def para(text: str) -> str:
    """``text`` wrapped for a terminal (the help keeps line breaks as written)."""
    return textwrap.fill(" ".join(text.split()), width=79)


class InputError(HopperpinError, ValueError):
    """A command-line input is unusable; the message is shown as is."""


class Parser(argparse.ArgumentParser):
    """An ArgumentParser that takes no abbreviated option and says a usage error in one line.

    The line names the bad option or word, with the closest known one.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        #: The subcommands' parsers, by name (set by :func:`hopperpin.cli.build_parser`).
        self.commands: dict[str, Parser] = {}

    def option_strings(self) -> list[str]:
        """Every option this parser takes (``--duration``, ``-q``, ...)."""
        return [s for action in self._actions for s in action.option_strings]

    def value_options(self) -> set[str]:
        """The options that take a value."""
        return {s for action in self._actions if action.nargs != 0 for s in action.option_strings}

    def error(self, message: str) -> NoReturn:
        """Exit with a usage error in one line, with the closest choice to a bad one."""
        found = re.search(r"invalid choice: '?([^' ]*)'? \(choose from (.*)\)", message)
        if found:
            choices = [c.strip(" '") for c in found.group(2).split(",")]
            message = message[: found.end(0)] + did_you_mean(found.group(1), choices)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message} (see '{self.prog} --help')\n")

    def unrecognized(self, extras: list[str]) -> NoReturn:
        """Refuse the first argument this parser did not take, with the closest option."""
        word = extras[0]
        if word.startswith("-"):
            name = word.partition("=")[0]
            longer = [o for o in self.option_strings() if o.startswith(name)]
            hint = f"; did you mean {' or '.join(longer)}?" if longer else ""
            self.error(
                f"unrecognized option {name}" + (hint or did_you_mean(name, self.option_strings()))
            )
        self.error(f"unexpected argument {word!r}")


#: A command-line word that is a negative number (``-1e-4``, ``-.5``, ``-inf``).
_NEGATIVE_NUMBER = re.compile(r"^-(\d|\.\d|inf|nan)", re.IGNORECASE)


def attach_negative_values(parser: Parser, argv: list[str]) -> list[str]:
    """``--dt -1e-4`` as ``--dt=-1e-4``, so that a negative number is read as the option's
    (bad) value; argparse would take ``-1e-4`` for an option and say the value is missing."""
    takes_value = parser.value_options().union(
        *(command.value_options() for command in parser.commands.values())
    )
    out: list[str] = []
    i = 0
    while i < len(argv):
        word = argv[i]
        if word == "--":
            return out + argv[i:]
        nxt = argv[i + 1] if i + 1 < len(argv) else ""
        if word in takes_value and _NEGATIVE_NUMBER.match(nxt):
            try:
                float(nxt)
            except ValueError:
                pass
            else:
                out.append(f"{word}={nxt}")
                i += 2
                continue
        out.append(word)
        i += 1
    return out


def report_error(message: str) -> None:
    """``hopperpin: error: <message>`` on stderr."""
    print(f"{PROG}: error: {message}", file=sys.stderr)


def report_warning(message: str) -> None:
    """``hopperpin: warning: <message>`` on stderr."""
    print(f"{PROG}: warning: {message}", file=sys.stderr)


def describe_error(exc: BaseException) -> str:
    """One line for an input error, naming its file, field and value when known."""
    message = " ".join(str(exc).split())
    parts: list[str] = []
    path = getattr(exc, "path", None)
    if isinstance(exc, ConfigError) and path is not None and str(path) not in message:
        parts.append(str(path))
    field = getattr(exc, "field", None)
    if isinstance(exc, ParameterError) and field and field not in message:
        value = getattr(exc, "value", None)
        parts.append(f"field {field!r} = {value!r}")
    parts.append(message)
    return ": ".join(parts)


def describe_os_error(exc: OSError) -> str:
    if exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)


def check_input_file(option: str, path: Path, what: str) -> None:
    """Refuse an input path that is missing or not a regular file, before it is opened.

    Raises:
        InputError: ``<option> <path>: no such <what>`` or ``... is a FIFO (named pipe),
            not a regular file``.
    """
    from hopperpin.files import check_regular

    try:
        if not check_regular(path):
            raise InputError(f"{option} {path}: no such {what}")
    except OSError as exc:
        raise InputError(f"{option} {path}: {exc.strerror}") from exc


def check_output_file(option: str, path: Path) -> None:
    """Refuse, before any work, an output file that cannot be written as asked: a folder, a
    FIFO, a device or a socket at the path (which an atomic rename would replace), a name
    too long, or a folder that cannot be written in.

    Raises:
        InputError: ``<option> <path>: <why>``.
    """
    from hopperpin.files import NAME_MAX, NotRegularFileError, check_regular
    from hopperpin.io.outputs import check_writable

    if len(path.name.encode("utf-8", "surrogateescape")) > NAME_MAX:
        shown = format_value(str(path), limit=60)
        raise InputError(f"{option} {shown}: a file name of more than {NAME_MAX} bytes")
    try:
        check_regular(path)
    except IsADirectoryError as exc:
        raise InputError(f"{option} {path}: is a folder; give the file to write") from exc
    except NotRegularFileError as exc:
        raise InputError(f"{option} {path}: {exc.strerror}; hopperpin replaces only files") from exc
    except OSError as exc:
        raise InputError(f"{option} {path}: {exc.strerror or exc}") from exc
    try:
        check_writable(path.parent)
    except OSError as exc:
        raise InputError(f"{option} {path}: {exc.filename}: {exc.strerror}") from exc


@contextlib.contextmanager
def writing(option: str, path: Path) -> Iterator[None]:
    """A failed write of the file an option names, said of the option and the path given."""
    try:
        yield
    except OSError as exc:
        raise InputError(f"{option} {path}: {exc.strerror or exc}") from exc


def attributed(args: argparse.Namespace, exc: ParameterError) -> InputError:
    """A run's ParameterError (a size check, say) as an InputError naming where its field was
    set: the option that set it, else the configuration file."""
    given = option_overrides(args)
    if exc.field in given:
        return InputError(f"{given[exc.field][0]}: {describe_error(exc)}")
    config = getattr(args, "config", None)
    if config is not None and str(config) not in str(exc):
        return InputError(f"{config}: {describe_error(exc)}")
    return InputError(describe_error(exc))


# --------------------------------------------------------------------------- a run's fields
#: The command-line options that set a run's fields, option dest -> dotted field name.
OPTION_FIELDS: dict[str, str] = {
    "duration": "sim.duration",
    "dt": "sim.dt",
    "log_every": "sim.log_every",
    "integrator": "sim.integrator",
    "desired_speed": "controller.desired_speed",
    "urdf": "model.path",
}


def _option(dest: str) -> str:
    return "--" + dest.replace("_", "-")


def parse_set(text: str) -> tuple[str, Any]:
    """``FIELD=VALUE`` of ``--set``: the dotted field and the value read as a TOML literal.

    ``1e-4``, ``true``, ``[0, 0.5, 0, 0.52, -1.05, 0.52]`` and ``"text"`` are
    TOML literals; anything else (``linearly_implicit_euler``, ``my run``) is
    taken as a string.

    Raises:
        InputError: No ``=``, or nothing before it.
    """
    name, sep, raw = text.partition("=")
    name = name.strip()
    if not sep or not name:
        raise InputError(f"--set {text!r}: expected FIELD=VALUE, e.g. --set sim.duration=3")
    raw = raw.strip()
    try:
        doc = tomllib.loads(f"value = {raw}")
    except tomllib.TOMLDecodeError:
        return name, raw
    return name, doc["value"] if list(doc) == ["value"] else raw


def option_overrides(args: argparse.Namespace) -> dict[str, tuple[str, Any]]:
    """The fields ``simulate``'s options set: dotted name -> (the option, the value).

    Raises:
        InputError: A field set by two options, or a malformed ``--set``.
    """
    out: dict[str, tuple[str, Any]] = {}

    def put(field: str, option: str, value: Any) -> None:
        if field in out:
            raise InputError(f"{option}: {field} is already set by {out[field][0]}")
        out[field] = (option, value)

    for dest, field in OPTION_FIELDS.items():
        value = getattr(args, dest, None)
        if value is not None:
            put(field, _option(dest), str(value) if isinstance(value, Path) else value)
    for text in getattr(args, "set", None) or ():
        field, value = parse_set(text)
        put(field, "--set", value)
    return out


def run_config_from_args(args: argparse.Namespace) -> Any:
    """The RunConfig that ``simulate``'s options describe.

    The base is the scenario or the configuration file; the options are
    applied over it by :meth:`~hopperpin.run.scenarios.RunConfig.with_overrides`,
    as the file's own fields were. No step-size warning is issued here (the
    command checks the final configuration once, :func:`hopperpin.cli.simulate.run`).

    Raises:
        InputError, ConfigError, ParameterError: A bad option or file.
    """
    from hopperpin.run.scenarios import get_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StiffnessWarning)
        if args.config is not None:
            check_input_file("--config", args.config, "configuration file")
            from hopperpin.run.config import load_config

            cfg = load_config(args.config)
        else:
            cfg = get_scenario(args.scenario or "paper")
        given = option_overrides(args)
        try:
            return cfg.with_overrides({field: value for field, (_, value) in given.items()})
        except ParameterError as exc:
            if exc.field in given:
                raise InputError(f"{given[exc.field][0]}: {exc}") from exc
            options = ", ".join(dict.fromkeys(option for option, _ in given.values()))
            raise InputError(f"{exc} (with {options})") from exc


def check_optional(figures: bool, animation: bool) -> None:
    """Fail before a long run if a package the outputs need is missing."""
    if figures:
        try:
            import matplotlib  # noqa: F401
        except ImportError as exc:
            raise InputError(
                "the figures need matplotlib, which hopperpin depends on but which is not "
                "installed: pip install matplotlib, or pass --no-figures"
            ) from exc
    if animation:
        try:
            import meshcat  # noqa: F401
        except ImportError as exc:
            raise InputError(
                "the animation needs meshcat, which hopperpin depends on but which is not "
                "installed: pip install meshcat, or pass --no-animation"
            ) from exc


class Progress:
    """A progress bar on stderr over simulated time (tqdm if installed)."""

    def __init__(self, duration: float, enabled: bool) -> None:
        self._bar = None
        self._duration = duration
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            return
        self._bar = tqdm(
            total=duration,
            file=sys.stderr,
            unit="s",
            bar_format="simulating {percentage:3.0f}%|{bar}| {n:.2f}/{total:.2f} s "
            "[{elapsed}<{remaining}]",
            leave=False,
        )

    def __call__(self, fraction: float) -> None:
        if self._bar is not None:
            self._bar.update(min(1.0, max(0.0, fraction)) * self._duration - self._bar.n)

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None


def jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into plain Python, NaN/inf into None."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def write_json(path: Path, payload: dict[str, Any]) -> Path:
    from hopperpin.files import atomic_write

    with atomic_write(path, "w") as handle:
        json.dump(jsonable(payload), handle, indent=2, sort_keys=False, allow_nan=False)
        handle.write("\n")
    return path


# --------------------------------------------------------------------------- saved results
def load_results(path: Path, purpose: str) -> Any:
    """The results in ``path``, which must hold a sample (``purpose``: what for)."""
    from hopperpin.engine.results import SimResult

    result = SimResult.load(path)
    if len(result) == 0:
        raise ResultsFormatError(f"{path}: holds no samples, so nothing {purpose}")
    return result


# --------------------------------------------------------------------------- run options
#: The options that set one field of the run each, in the order of the help, by name; the
#: field each sets is in :data:`OPTION_FIELDS`.
RUN_FIELD_OPTIONS = ("duration", "desired_speed", "dt", "integrator", "urdf", "log_every")

#: What ``--set`` says in ``simulate --help``.
SET_HELP = (
    "set any field by its dotted name, as in a configuration file, e.g. "
    "--set ground.normal_stiffness=2e4 --set sim.control_period=1e-3 (repeatable; VALUE "
    'is a TOML literal: 1e-4, true, [0, 0.5, 0, 0.52, -1.05, 0.52], "text"; other '
    "text is a string)"
)


def add_run_source(parser: argparse.ArgumentParser, taken: str | None = None) -> None:
    """``--scenario NAME`` or ``--config FILE``, one of the two: where the run comes from.

    Args:
        parser: The command's parser.
        taken: What the command takes from the run (``"the ground, time step and initial
            state"``); ``None``: the whole run.
    """
    from hopperpin.run.scenarios import SCENARIOS

    shipped = f"a shipped scenario: {', '.join(SCENARIOS)} (default: paper)"
    source = parser.add_mutually_exclusive_group()
    if taken is None:
        source.add_argument("--scenario", metavar="NAME", choices=list(SCENARIOS), help=shipped)
        source.add_argument(
            "--config",
            metavar="FILE",
            type=Path,
            help="a TOML configuration file describing the run",
        )
        return
    source.add_argument(
        "--scenario", metavar="NAME", choices=list(SCENARIOS), help=f"{taken} of {shipped}"
    )
    source.add_argument(
        "--config", metavar="FILE", type=Path, help=f"{taken} of a configuration file"
    )


def add_run_fields(
    parser: argparse.ArgumentParser,
    fields: Sequence[str] = RUN_FIELD_OPTIONS,
    set_help: str = SET_HELP,
) -> None:
    """The options that set fields of the run: those of ``fields`` (of
    :data:`RUN_FIELD_OPTIONS`), then ``--set FIELD=VALUE``.

    Raises:
        KeyError: A name in ``fields`` that is no run option.
    """
    options: dict[str, dict[str, Any]] = {
        "duration": {"metavar": "SECONDS", "type": float, "help": "simulated time [s]"},
        "desired_speed": {
            "metavar": "M_PER_S",
            "type": float,
            "help": "desired forward speed [m/s]",
        },
        "dt": {"metavar": "SECONDS", "type": float, "help": "physics time step [s]"},
        "integrator": {
            "choices": INTEGRATORS,
            "help": f"time stepping (default: {SimParams().integrator}; linearly_implicit_euler"
            " is stable at larger --dt)",
        },
        "urdf": {
            "metavar": "PATH",
            "type": Path,
            "help": "robot description (default: the shipped one)",
        },
        "log_every": {
            "metavar": "K",
            "type": int,
            "help": "record one sample every K physics steps",
        },
    }
    for dest in fields:
        parser.add_argument(_option(dest), **options[dest])
    parser.add_argument("--set", metavar="FIELD=VALUE", action="append", help=set_help)


def add_run_options(
    parser: argparse.ArgumentParser,
    fields: Sequence[str] = RUN_FIELD_OPTIONS,
    set_help: str = SET_HELP,
) -> None:
    """The run options of a command that runs the run: where it comes from
    (:func:`add_run_source`), then the fields it sets (:func:`add_run_fields`)."""
    add_run_source(parser)
    add_run_fields(parser, fields, set_help)
