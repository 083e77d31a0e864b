"""The ``hopperpin`` command line: simulate, plot, animate and inspect the hopper.

Subcommands:

* ``simulate``: run a shipped scenario or a TOML configuration file and write
  the results (``results.npz``; ``results.csv`` with ``--csv``), a
  ``summary.json`` with the hop metrics, the paper's Figs. 6-11 (PNG and SVG)
  and ``animation.html`` (a 3-D replay that plays offline in a web browser).
* ``plot``: the figures from saved results.
* ``animate``: replay saved results in a live meshcat viewer (or write the
  offline HTML replay with ``--html``).
* ``info``: the robot model: masses, joints, frames, nq and nv.
* ``export``: the robot in another format: ``--mjcf FILE`` writes it as a
  MuJoCo model (:mod:`hopperpin.io.mjcf`).

Exit codes:

* 0: success;
* 1: the run fell or diverged (the results so far are saved);
* 2: bad input: an unknown scenario, a bad option value, a bad or missing
  configuration, model or results file, a path that is not a regular file
  (a FIFO, a device, a socket, a folder where a file belongs), or a missing
  optional package; one line on stderr names the file or option, field and
  value, and nothing is written (docs/input.md);
* 130: interrupted with Ctrl-C (the results so far are saved).

Every file is written atomically (to a temporary file, then renamed), so an
interrupted command never leaves a half-written file; ``simulate`` writes a
run's outputs into a staging folder and then replaces the previous run's
outputs with them as a set (:mod:`hopperpin.io.outputs`).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import re
import sys
import textwrap
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any, NoReturn

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

from hopperpin.exceptions import (
    ConfigError,
    HopperpinError,
    MissingOptionalDependency,
    ModelError,
    ParameterError,
    ResultsFormatError,
    StiffnessWarning,
    did_you_mean,
    format_value,
)
from hopperpin.params import INT_MAX, INTEGRATORS, SimParams

#: Exit codes.
EXIT_OK = 0
EXIT_RUN_FAILED = 1
EXIT_BAD_INPUT = 2
EXIT_INTERRUPTED = 130

_STATUS_EXIT = {
    "completed": EXIT_OK,
    "fell": EXIT_RUN_FAILED,
    "diverged": EXIT_RUN_FAILED,
    "interrupted": EXIT_INTERRUPTED,
}

_PROG = "hopperpin"

_EPILOG = """\
examples:
  hopperpin simulate                          the paper's run (Section IV), into out/paper/
  hopperpin simulate --scenario drop --duration 1 --out out/drop
  hopperpin simulate --desired-speed 0.5 --no-animation
  hopperpin simulate --config my_run.toml --quiet --csv
  hopperpin plot out/paper/results.npz --out figures/
  hopperpin animate out/paper/results.npz --speed 0.5
  hopperpin animate out/paper/results.npz --html replay.html
  hopperpin info
  hopperpin export --mjcf hopper.xml          the robot as a MuJoCo model

exit codes:
  0    success
  1    the run fell or diverged (the results so far are saved)
  2    bad input (unknown scenario, bad value, bad or missing file, missing package)
  130  interrupted with Ctrl-C (the results so far are saved)
"""


def _para(text: str) -> str:
    """``text`` wrapped for a terminal (the help keeps line breaks as written)."""
    return textwrap.fill(" ".join(text.split()), width=79)


class InputError(HopperpinError, ValueError):
    """A command-line input is unusable; the message is shown as is."""


# --------------------------------------------------------------------------- parser
class _Parser(argparse.ArgumentParser):
    """An ArgumentParser that takes no abbreviated option and says a usage error in one line.

    The line names the bad option or word, with the closest known one.
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        kwargs.setdefault("allow_abbrev", False)
        super().__init__(*args, **kwargs)
        #: The subcommands' parsers, by name (set by :func:`build_parser`).
        self.commands: dict[str, _Parser] = {}

    def option_strings(self) -> list[str]:
        """Every option this parser takes (``--duration``, ``-q``, ...)."""
        return [s for action in self._actions for s in action.option_strings]

    def value_options(self) -> set[str]:
        """The options that take a value."""
        return {s for action in self._actions if action.nargs != 0 for s in action.option_strings}

    def error(self, message: str) -> NoReturn:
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


def _attach_negative_values(parser: _Parser, argv: list[str]) -> list[str]:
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


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``hopperpin`` command."""
    from hopperpin.run.scenarios import SCENARIO_DESCRIPTIONS, SCENARIOS

    parser = _Parser(
        prog=_PROG,
        description=_para(
            "Model, simulate, control and show a planar one-legged hopping robot with a "
            "foot (Pinocchio). Run 'hopperpin COMMAND --help' for a command's options."
        ),
        epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    from hopperpin import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    parser.commands = sub.choices  # type: ignore[assignment]

    # simulate ----------------------------------------------------------------
    sim = sub.add_parser(
        "simulate",
        help="run a scenario or a configuration file and write results, figures, animation",
        description=_para(
            "Run a simulation and write into DIR: results.npz (every channel; with --csv also "
            "results.csv), summary.json (status, message, wall time, hop metrics), the "
            "paper's Figs. 6-11 "
            "as PNG and SVG, and animation.html (a 3-D replay that plays offline in a web "
            "browser). Options given here override the scenario's or the file's values, "
            "field by field, as the file overrides the scenario's."
        ),
        epilog=(
            "scenarios:\n"
            + "".join(f"  {name:<10} {SCENARIO_DESCRIPTIONS[name]}\n" for name in SCENARIOS)
            + "\nexamples:\n"
            "  hopperpin simulate --scenario paper --duration 6\n"
            "  hopperpin simulate --config run.toml --out out/run1 --no-animation\n"
            "  hopperpin simulate --set ground.normal_stiffness=2e4 --set sim.duration=5\n\n"
            "exit codes: 0 completed, 1 fell or diverged, 2 bad input, 130 interrupted"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    source = sim.add_mutually_exclusive_group()
    source.add_argument(
        "--scenario",
        metavar="NAME",
        choices=list(SCENARIOS),
        help=f"a shipped scenario: {', '.join(SCENARIOS)} (default: paper)",
    )
    source.add_argument(
        "--config", metavar="FILE", type=Path, help="a TOML configuration file describing the run"
    )
    sim.add_argument("--duration", metavar="SECONDS", type=float, help="simulated time [s]")
    sim.add_argument(
        "--desired-speed", metavar="M_PER_S", type=float, help="desired forward speed [m/s]"
    )
    sim.add_argument("--dt", metavar="SECONDS", type=float, help="physics time step [s]")
    sim.add_argument(
        "--integrator",
        choices=INTEGRATORS,
        help=f"time stepping (default: {SimParams().integrator}; linearly_implicit_euler is"
        " stable at larger --dt)",
    )
    sim.add_argument(
        "--urdf", metavar="PATH", type=Path, help="robot description (default: the shipped one)"
    )
    sim.add_argument(
        "--log-every", metavar="K", type=int, help="record one sample every K physics steps"
    )
    sim.add_argument(
        "--set",
        metavar="FIELD=VALUE",
        action="append",
        help="set any field by its dotted name, as in a configuration file, e.g. "
        "--set ground.normal_stiffness=2e4 --set sim.control_period=1e-3 (repeatable; VALUE "
        'is a TOML literal: 1e-4, true, [0, 0.5, 0, 0.52, -1.05, 0.52], "text"; other '
        "text is a string)",
    )
    sim.add_argument(
        "--out",
        metavar="DIR",
        type=Path,
        help="output folder (default: out/<the run's name>); a run's outputs replace the "
        "previous run's there as a set",
    )
    sim.add_argument(
        "--csv",
        action="store_true",
        help="also write results.csv, every channel as a column, one row per logged sample "
        "(about 1.2 kB a row: 0.23 GB for the paper's 20 s at --log-every 1); from saved "
        "results, in Python: SimResult.load('results.npz').to_csv('results.csv')",
    )
    sim.add_argument("--no-figures", action="store_true", help="do not write Figs. 6-11")
    sim.add_argument("--no-animation", action="store_true", help="do not write animation.html")
    sim.add_argument(
        "--quiet", "-q", action="store_true", help="no progress bar and no report; errors only"
    )
    sim.set_defaults(func=cmd_simulate)

    # plot --------------------------------------------------------------------
    plot = sub.add_parser(
        "plot",
        help="draw the paper's Figs. 6-11 from saved results",
        description=_para("Draw Figs. 6-11 of the paper from a results.npz written by 'simulate'."),
        epilog="example:\n  hopperpin plot out/paper/results.npz --out figures/ --format png",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    plot.add_argument("results", metavar="RESULTS.npz", type=Path, help="saved results")
    plot.add_argument(
        "--out", metavar="DIR", type=Path, help="output folder (default: the results' folder)"
    )
    plot.add_argument(
        "--format",
        dest="formats",
        action="append",
        choices=["png", "svg", "pdf"],
        help="file format; repeat for several (default: png and svg)",
    )
    plot.set_defaults(func=cmd_plot)

    # animate -----------------------------------------------------------------
    anim = sub.add_parser(
        "animate",
        help="replay saved results in a 3-D viewer (meshcat)",
        description=_para(
            "Replay a results.npz in a live meshcat viewer, served on 127.0.0.1 only: open "
            "the address printed in a web browser. With --html, write the offline replay "
            "instead (one HTML file with play, pause and speed controls)."
        ),
        epilog=(
            "examples:\n"
            "  hopperpin animate out/paper/results.npz --speed 0.25 --open\n"
            "  hopperpin animate out/paper/results.npz --html replay.html"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    anim.add_argument("results", metavar="RESULTS.npz", type=Path, help="saved results")
    anim.add_argument(
        "--speed",
        metavar="FACTOR",
        type=float,
        default=1.0,
        help="playback speed, simulated seconds per second (default: 1, real time)",
    )
    anim.add_argument("--fps", type=float, default=30.0, help="frames per second (default: 30)")
    anim.add_argument(
        "--open",
        action="store_true",
        help="open the viewer (or, with --html, the file written) in a web browser",
    )
    anim.add_argument(
        "--no-wait", action="store_true", help="play at once, without waiting for a browser"
    )
    anim.add_argument(
        "--keep-open",
        action="store_true",
        help="after the replay, keep the viewer open until Ctrl-C",
    )
    anim.add_argument(
        "--html", metavar="FILE", type=Path, help="write the offline HTML replay to FILE"
    )
    anim.set_defaults(func=cmd_animate)

    # info --------------------------------------------------------------------
    info = sub.add_parser(
        "info",
        help="describe the robot model: masses, joints, frames, nq and nv",
        description="Describe the robot model built from a URDF (default: the shipped one).",
    )
    info.add_argument("--urdf", metavar="PATH", type=Path, help="a hopper URDF file")
    info.set_defaults(func=cmd_info)

    # export ------------------------------------------------------------------
    export = sub.add_parser(
        "export",
        help="write the robot in another format (--mjcf: a MuJoCo model)",
        description=_para(
            "Write the robot as a MuJoCo model (MJCF), every mechanical value read from the "
            "URDF through Pinocchio, with the URDF's visual shapes and collision shapes for "
            "every link (the foot's: its heel and toe), on the scenario's or the file's "
            "ground: its profile (a plane when flat, else boxes, and a height field for "
            "rough ground) and its contact mapped from the ground constants (K_n, D_n, mu), "
            "with the time step. The keyframe 'initial' is the run's initial state, "
            "'standing' its posture with the sole on the ground. The controller is not "
            "exported: data.ctrl holds the ankle, knee and hip torques. Load it with "
            "mujoco.MjModel.from_xml_path(FILE); its mass matrix equals Pinocchio's. Pushes "
            "have no MJCF form: a run with pushes is refused unless --without-pushes leaves "
            "them out."
        ),
        epilog=(
            "examples:\n  hopperpin export --mjcf hopper.xml --set ground.normal_stiffness=2e4\n"
            "  hopperpin export --mjcf slope.xml --scenario slope"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    export.add_argument(
        "--mjcf", metavar="FILE", type=Path, required=True, help="the MJCF file to write"
    )
    export_source = export.add_mutually_exclusive_group()
    export_source.add_argument(
        "--scenario",
        metavar="NAME",
        choices=list(SCENARIOS),
        help=(
            "the ground, time step and initial state of a shipped scenario: "
            f"{', '.join(SCENARIOS)} (default: paper)"
        ),
    )
    export_source.add_argument(
        "--config",
        metavar="FILE",
        type=Path,
        help="the ground, time step and initial state of a configuration file",
    )
    export.add_argument(
        "--without-pushes",
        action="store_true",
        help="export a run with pushes without them (with a warning); refused otherwise",
    )
    export.add_argument(
        "--urdf", metavar="PATH", type=Path, help="robot description (default: the shipped one)"
    )
    export.add_argument(
        "--set",
        metavar="FIELD=VALUE",
        action="append",
        help="set a field by its dotted name, as for simulate (e.g. --set sim.dt=2e-4)",
    )
    export.set_defaults(func=cmd_export)

    # stability ---------------------------------------------------------------
    stab = sub.add_parser(
        "stability",
        help="the periodic gait at the apex of the hip and its Floquet multipliers",
        description=_para(
            "Run the scenario or the configuration file, find its periodic gait as the "
            "fixed point of the return map at the apex of the hip (Newton, every "
            "perturbed hop run as one batch), and the gait's Floquet multipliers with "
            "their accuracy; print them and write them to a JSON file (docs/stability.md)."
        ),
        epilog=(
            "examples:\n"
            "  hopperpin stability --scenario paper\n"
            "  hopperpin stability --config run.toml --out stability.json\n"
            "  hopperpin stability --set controller.foot_placement_gain=0.04\n\n"
            "exit codes: 0 found, 1 no periodic gait found, 2 bad input, 130 interrupted"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    stab_source = stab.add_mutually_exclusive_group()
    stab_source.add_argument(
        "--scenario",
        metavar="NAME",
        choices=list(SCENARIOS),
        help=f"a shipped scenario: {', '.join(SCENARIOS)} (default: paper)",
    )
    stab_source.add_argument(
        "--config", metavar="FILE", type=Path, help="a TOML configuration file describing the run"
    )
    stab.add_argument(
        "--set",
        metavar="FIELD=VALUE",
        action="append",
        help="set a field by its dotted name, as for simulate (repeatable)",
    )
    stab.add_argument(
        "--step",
        metavar="H",
        type=float,
        help="difference step, in units of each coordinate's scale (default: 0.04)",
    )
    stab.add_argument(
        "--out",
        metavar="FILE",
        type=Path,
        help="the JSON file to write (default: out/<the run's name>/stability.json)",
    )
    stab.add_argument("--quiet", "-q", action="store_true", help="no report; errors only")
    stab.set_defaults(func=cmd_stability)
    # sweep -------------------------------------------------------------------
    sweep = sub.add_parser(
        "sweep",
        help="run many runs of a sweep spec (grid, list or random samples) into one table",
        description=_para(
            "Run every run of a sweep specification (a TOML file: fields of a scenario or "
            "configuration by dotted name, as a grid, a list or seeded random samples) and "
            "write into DIR: sweep.csv (one row per run: status, hop figures and, if the spec "
            "asks, Floquet multipliers), sweep.json (the spec, the columns' units and "
            "meanings) and the figures of a 1-D or 2-D sweep. The runs go in batches to "
            "worker processes on this machine (default), to this process (--workers 0) or "
            "to a Dask cluster (--scheduler). Finished runs are kept in DIR/journal.jsonl as "
            "they finish: a killed sweep, run again, does only the runs it had not finished."
        ),
        epilog=(
            "examples:\n"
            "  hopperpin sweep configs/sweeps/speed_stiffness.toml\n"
            "  hopperpin sweep my_sweep.toml --out out/s1 --workers 2\n"
            "  hopperpin sweep my_sweep.toml --scheduler tcp://10.0.0.5:8786\n\n"
            "exit codes: 0 every run done (whatever its outcome), 1 the workers failed, "
            "2 bad input, 130 interrupted (run the same command again to resume)"
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sweep.add_argument("spec", metavar="SPEC.toml", type=Path, help="the sweep specification")
    sweep.add_argument(
        "--out", metavar="DIR", type=Path, help="output folder (default: out/<the sweep's name>)"
    )
    sweep.add_argument(
        "--workers",
        metavar="N",
        type=int,
        help="worker processes on this machine (default: one per core; 0: this process)",
    )
    sweep.add_argument(
        "--scheduler",
        metavar="tcp://HOST:PORT",
        help="run on a Dask cluster (needs the cluster extra: pip install 'hopperpin[cluster]')",
    )
    sweep.add_argument(
        "--restart",
        action="store_true",
        help="discard the runs a previous sweep left in DIR and start over (default: resume)",
    )
    sweep.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    sweep.add_argument(
        "--quiet", "-q", action="store_true", help="no progress bar and no report; errors only"
    )
    sweep.set_defaults(func=cmd_sweep)
    return parser


# --------------------------------------------------------------------------- entry point
def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``hopperpin`` command.

    Args:
        argv: The arguments (without the program name); ``None`` reads
            ``sys.argv``.

    Returns:
        The exit code (see the module docstring).
    """
    parser = build_parser()
    words = _attach_negative_values(parser, list(sys.argv[1:] if argv is None else argv))
    try:
        args, extras = parser.parse_known_args(words)
        if extras:
            parser.commands.get(args.command, parser).unrecognized(extras)
    except SystemExit as exc:  # --help, --version, or a usage error
        return exc.code if isinstance(exc.code, int) else EXIT_BAD_INPUT
    if args.command is None:
        parser.print_help(sys.stderr)
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args))
    except KeyboardInterrupt:
        _error("interrupted")
        return EXIT_INTERRUPTED
    except (
        ParameterError,
        ModelError,
        ResultsFormatError,
        MissingOptionalDependency,
        InputError,
    ) as exc:
        _error(describe_error(exc))
        return EXIT_BAD_INPUT
    except OSError as exc:
        _error(_describe_os_error(exc))
        return EXIT_BAD_INPUT
    except MemoryError as exc:  # a size no check caught first: still one line, not a traceback
        _error(f"not enough memory: {' '.join(str(exc).split()) or 'an allocation failed'}")
        return EXIT_BAD_INPUT


def _error(message: str) -> None:
    print(f"{_PROG}: error: {message}", file=sys.stderr)


def _warn(message: str) -> None:
    print(f"{_PROG}: warning: {message}", file=sys.stderr)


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


def _describe_os_error(exc: OSError) -> str:
    if exc.filename is not None:
        return f"{exc.filename}: {exc.strerror or exc}"
    return str(exc)


def _check_input_file(option: str, path: Path, what: str) -> None:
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


def _check_output_file(option: str, path: Path) -> None:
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
def _writing(option: str, path: Path) -> Iterator[None]:
    """A failed write of the file an option names, said of the option and the path given."""
    try:
        yield
    except OSError as exc:
        raise InputError(f"{option} {path}: {exc.strerror or exc}") from exc


def _attributed(args: argparse.Namespace, exc: ParameterError) -> InputError:
    """A run's ParameterError (a size check, say) as an InputError naming where its field was
    set: the option that set it, else the configuration file."""
    given = option_overrides(args)
    if exc.field in given:
        return InputError(f"{given[exc.field][0]}: {describe_error(exc)}")
    config = getattr(args, "config", None)
    if config is not None and str(config) not in str(exc):
        return InputError(f"{config}: {describe_error(exc)}")
    return InputError(describe_error(exc))


# --------------------------------------------------------------------------- simulate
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
    command checks the final configuration once, :func:`cmd_simulate`).

    Raises:
        InputError, ConfigError, ParameterError: A bad option or file.
    """
    from hopperpin.run.scenarios import get_scenario

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", StiffnessWarning)
        if args.config is not None:
            _check_input_file("--config", args.config, "configuration file")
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


def _check_optional(figures: bool, animation: bool) -> None:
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


class _Progress:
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


def cmd_simulate(args: argparse.Namespace) -> int:
    """``hopperpin simulate``: run, then write results, summary, figures and animation."""
    wall0 = time.perf_counter()
    cfg = run_config_from_args(args)
    figures = not args.no_figures
    animation = not args.no_animation
    _check_optional(figures, animation)
    from hopperpin.files import sigint_deferred
    from hopperpin.io.outputs import OutputFolder, check_replaceable, check_writable, safe_name

    out_dir = args.out if args.out is not None else Path("out") / safe_name(cfg.name)
    try:
        check_writable(out_dir)
        check_replaceable(out_dir)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: {exc.filename}: {exc.strerror}") from exc
    hopper = cfg.load_model()
    from hopperpin.run.step_size import step_size_warning

    advice = step_size_warning(cfg, hopper)
    if advice is not None:
        _warn(advice)
    say: Callable[[str], None] = (lambda _msg: None) if args.quiet else print

    progress = _Progress(cfg.sim.duration, enabled=not args.quiet and sys.stderr.isatty())
    try:
        result = cfg.run(hopper, progress=progress)
    except ParameterError as exc:  # a size the run checks (its samples' memory)
        raise _attributed(args, exc) from exc
    finally:
        progress.close()
    code = _STATUS_EXIT.get(result.status, EXIT_RUN_FAILED)
    outcome = status_line(result)
    if code == EXIT_OK:
        say(outcome)

    # Written into a staging folder, then published as a set over the previous run's outputs.
    folder = OutputFolder(out_dir)
    stage = folder.staging
    table = ""
    try:
        # The results first, and finished even on a Ctrl-C (a second one stops at once).
        with sigint_deferred(second_stops=True, notice=_finishing_results):
            result.save(stage / "results.npz")
        if args.csv:
            result.to_csv(stage / "results.csv")
        summary, table = _summary(result, cfg, wall0, out_dir)
        _write_json(stage / "summary.json", summary)
        if figures:
            from hopperpin.figures.paper import save_figures

            save_figures(result, stage)
        if animation:
            from hopperpin.viz import export_html

            export_html(result, stage / "animation.html", hopper=hopper)
    except BaseException as exc:
        written = folder.publish()  # what is complete replaces the previous run's outputs
        if not isinstance(exc, KeyboardInterrupt):
            raise
        _error(
            f"interrupted while writing the outputs; complete files in {out_dir}: "
            f"{', '.join(p.name for p in written) or 'none'}"
        )
        return EXIT_INTERRUPTED
    written = folder.publish()
    if table:
        say(table)
    say(f"wrote {len(written)} files to {out_dir}")
    if code != EXIT_OK:
        print(f"{_PROG}: {outcome}; results saved in {out_dir}", file=sys.stderr)
    return code


def _finishing_results() -> None:
    print(f"{_PROG}: finishing results.npz (Ctrl-C again to stop at once)", file=sys.stderr)


def status_line(result: Any) -> str:
    """How a run ended, in one line: its message, led by its status unless it says it.

    ``completed: simulated 20 s in 200000 steps``, ``diverged: the state became
    non-finite at ...``, but ``the robot fell at ...`` and ``interrupted at ...``
    as they are.
    """
    message = " ".join(str(result.message).split())
    if re.search(rf"\b{re.escape(result.status)}\b", message):
        return message
    return f"{result.status}: {message}" if message else result.status


def _summary(result: Any, cfg: Any, wall0: float, out_dir: Path) -> tuple[dict[str, Any], str]:
    """The summary.json contents and the printable hop table."""
    from hopperpin import __version__
    from hopperpin.analysis.metrics import hop_metrics

    metrics = hop_metrics(result)
    t = result.t
    summary = {
        "status": result.status,
        "message": result.message,
        "scenario": cfg.name,
        "simulated_time": float(t[-1]) if len(t) else 0.0,
        "samples": len(result),
        "steps": result.record.steps,
        "engine": result.record.engine,
        "simulation_wall_time": result.record.wall_time,
        "wall_time": time.perf_counter() - wall0,
        "hop_metrics": _jsonable(metrics.to_dict()),
        "output_dir": str(out_dir),
        "hopperpin_version": __version__,
    }
    return summary, metrics.table() if metrics.hops else ""


def _jsonable(value: Any) -> Any:
    """``value`` with numpy scalars and arrays turned into plain Python, NaN/inf into None."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if hasattr(value, "tolist"):
        return _jsonable(value.tolist())
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _write_json(path: Path, payload: dict[str, Any]) -> Path:
    from hopperpin.files import atomic_write

    with atomic_write(path, "w") as handle:
        json.dump(_jsonable(payload), handle, indent=2, sort_keys=False, allow_nan=False)
        handle.write("\n")
    return path


# --------------------------------------------------------------------------- plot
def _load_results(path: Path, purpose: str) -> Any:
    """The results in ``path``, which must hold a sample (``purpose``: what for)."""
    from hopperpin.engine.results import SimResult

    result = SimResult.load(path)
    if len(result) == 0:
        raise ResultsFormatError(f"{path}: holds no samples, so nothing {purpose}")
    return result


def cmd_plot(args: argparse.Namespace) -> int:
    """``hopperpin plot``: Figs. 6-11 from saved results."""
    from hopperpin.figures.paper import save_figures
    from hopperpin.io.outputs import check_replaceable, check_writable

    result = _load_results(args.results, "to plot")
    out_dir = args.out if args.out is not None else args.results.parent
    try:
        check_writable(out_dir)
        check_replaceable(out_dir)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: {exc.filename}: {exc.strerror}") from exc
    formats = tuple(dict.fromkeys(args.formats)) if args.formats else ("png", "svg")
    written = save_figures(result, out_dir, formats=formats)
    print(f"wrote {len(written)} figures to {out_dir}")
    return EXIT_OK


# --------------------------------------------------------------------------- animate
def cmd_animate(args: argparse.Namespace) -> int:
    """``hopperpin animate``: a live replay, or the offline HTML replay with --html."""
    if not (args.speed > 0 and math.isfinite(args.speed)):
        raise InputError(f"--speed {args.speed!r}: must be a positive number")
    if not (0 < args.fps <= INT_MAX):  # the replay holds it as a 64-bit integer
        raise InputError(f"--fps {args.fps!r}: must be a positive number up to 2**63 - 1")
    from hopperpin import viz

    if args.html is not None:
        _check_output_file("--html", args.html)
    result = _load_results(args.results, "to replay")
    _check_replay_memory(result, args)
    if args.html is not None:
        with _writing("--html", args.html):
            path = viz.export_html(result, args.html, fps=args.fps)
        print(f"wrote {path}")
        if args.open and not _open_in_browser(Path(path).resolve().as_uri()):
            _warn(f"--open: no web browser could be opened here; open {path} in one yourself")
        return EXIT_OK
    open_browser = args.open
    if open_browser and not _browser_available():
        _warn("--open: no web browser can be opened here; open the viewer's address yourself")
        open_browser = False
    viz.replay(
        result,
        speed=args.speed,
        fps=args.fps,
        open_browser=open_browser,
        wait_for_browser=not args.no_wait,
        keep_open=args.keep_open,
    )
    return EXIT_OK


#: Memory per frame of a replay [bytes], for the live replay's frame schedule (48 measured) and
#: the HTML export's recorded animation (13-16 kB measured with tracemalloc at 400-1600 fps
#: on the drop scenario, 19 kB on a pushed run, whose push arrow adds three animated
#: nodes), with a margin; tests/cli/test_cli.py holds them above the measurement.
LIVE_FRAME_BYTES = 64
HTML_FRAME_BYTES = 24_000


def _check_replay_memory(result: Any, args: argparse.Namespace) -> None:
    """Refuse a frame rate (or a slow speed) whose frames would not fit in memory.

    Raises:
        InputError: One line naming the option and the memory it would need.
    """
    from hopperpin.memory import check_fits

    t = result.t
    span = float(t[-1] - t[0]) if len(t) else 0.0
    if args.html is not None:
        frames = span * max(1, round(args.fps))
        frames = float(math.floor(frames)) + 1 if math.isfinite(frames) else frames
        per_frame, what, option = HTML_FRAME_BYTES, "the HTML replay", f"--fps {args.fps:g}"
        advice = "lower --fps"
    else:
        frames = span * args.fps / args.speed + 1
        frames = float(math.floor(frames)) if math.isfinite(frames) else frames
        per_frame, what = LIVE_FRAME_BYTES, "the replay"
        option = f"--fps {args.fps:g}" + (f" at --speed {args.speed:g}" if args.speed != 1 else "")
        advice = "lower --fps or raise --speed"
    try:
        check_fits(
            frames * per_frame, field=option, value=args.fps, what=f"{frames:.4g} frames of {what}"
        )
    except ParameterError as exc:
        raise InputError(f"{option}: {exc.reason}; {advice}") from exc


def _browser_available() -> bool:
    """True if Python's :mod:`webbrowser` finds a browser to open a page in."""
    import webbrowser

    try:
        webbrowser.get()
    except webbrowser.Error:
        return False
    return True


def _open_in_browser(url: str) -> bool:
    """Open ``url`` in a web browser; False if none could be opened."""
    import webbrowser

    if not _browser_available():
        return False
    try:
        return bool(webbrowser.open(url))
    except webbrowser.Error:
        return False


# --------------------------------------------------------------------------- export
def cmd_export(args: argparse.Namespace) -> int:
    """``hopperpin export``: the robot as a MuJoCo model."""
    from hopperpin.io.mjcf import write_mjcf

    _check_output_file("--mjcf", args.mjcf)
    cfg = run_config_from_args(args)
    if cfg.pushes:
        # MJCF has no force that acts over a span of time: say so, never drop them unseen.
        source = f"--config {args.config}" if args.config else f"--scenario {args.scenario}"
        n = len(cfg.pushes)
        pushes = f"its {n} pushes are" if n > 1 else "its push is"
        if not args.without_pushes:
            raise InputError(
                f"{source}: {pushes} not exportable: MJCF has no timed external force "
                "(--without-pushes exports the run without them)"
            )
        _warn(f"{source}: {pushes} left out of {args.mjcf}: MJCF has no timed external force")
    hopper = cfg.load_model()
    with _writing("--mjcf", args.mjcf):
        path = write_mjcf(hopper, args.mjcf, cfg.ground, dt=cfg.sim.dt, initial=cfg.initial)
    print(f"wrote {path} (MuJoCo MJCF; load it with mujoco.MjModel.from_xml_path)")
    return EXIT_OK


# --------------------------------------------------------------------------- stability
def cmd_stability(args: argparse.Namespace) -> int:
    """``hopperpin stability``: the periodic gait and its Floquet multipliers, to JSON."""
    from hopperpin.analysis.gait import DEFAULT_STEP, gait_stability
    from hopperpin.io.outputs import safe_name

    cfg = run_config_from_args(args)
    step = DEFAULT_STEP if args.step is None else args.step
    if not (step > 0 and math.isfinite(step)):
        raise InputError(f"--step {args.step!r}: must be a positive number")
    out = args.out if args.out is not None else Path("out") / safe_name(cfg.name) / "stability.json"
    _check_output_file("--out", out)
    try:
        result = gait_stability(cfg, step=step)
    except ParameterError as exc:  # a size the runs check (their samples' memory)
        raise _attributed(args, exc) from exc
    failed = result.status == "failed"
    if not args.quiet and not failed:  # a failure is said once, on stderr, below
        print(result.table())
    with _writing("--out", out):
        _write_json(out, result.to_dict())
    if not args.quiet:
        print(f"wrote {out}")
    if failed:
        _error(f"{cfg.name}: {result.message}")
        return EXIT_RUN_FAILED
    return EXIT_OK


# --------------------------------------------------------------------------- sweep
#: The most worker processes ``--workers`` asks for (beyond any machine's cores; a count the
#: process pool's queues cannot hold was a traceback).
MAX_WORKERS = 4096


def cmd_sweep(args: argparse.Namespace) -> int:
    """``hopperpin sweep``: the runs of a spec into one table, resumed if interrupted."""
    from hopperpin.files import check_regular
    from hopperpin.io.outputs import check_writable, safe_name
    from hopperpin.sweeps.run import (
        DESCRIPTION_NAME,
        JOURNAL_NAME,
        TABLE_NAME,
        SweepError,
        run_sweep,
    )
    from hopperpin.sweeps.spec import load_sweep_spec
    from hopperpin.sweeps.table import FolderInUse, JournalMismatch

    if args.workers is not None and args.scheduler is not None:
        raise InputError("--workers and --scheduler: give one (a cluster's workers run the runs)")
    if args.workers is not None and not 0 <= args.workers <= MAX_WORKERS:
        raise InputError(
            f"--workers {format_value(args.workers)}: must be >= 0 (0: in this process) and "
            f"at most {MAX_WORKERS}"
        )
    if not args.no_figures:
        _check_optional(figures=True, animation=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", StiffnessWarning)
        spec = load_sweep_spec(args.spec)
    for warning in caught:
        _warn(" ".join(str(warning.message).split()))
    out_dir = args.out if args.out is not None else Path("out") / safe_name(spec.name)
    try:
        check_writable(out_dir)
        for name in (JOURNAL_NAME, TABLE_NAME, DESCRIPTION_NAME):
            check_regular(out_dir / name)
    except OSError as exc:
        raise InputError(f"--out {out_dir}: {exc.filename}: {exc.strerror}") from exc
    try:
        result = run_sweep(
            spec,
            out=out_dir,
            workers=args.workers,
            scheduler=args.scheduler,
            restart=args.restart,
            progress=not args.quiet and sys.stderr.isatty(),
        )
    except (JournalMismatch, FolderInUse) as exc:
        raise InputError(str(exc)) from exc
    except SweepError as exc:
        _error(f"{exc}; the finished runs are kept in {out_dir}")
        return EXIT_RUN_FAILED
    if not result.success:
        _error(result.message)
        return EXIT_INTERRUPTED
    written = list(result.files)
    if not args.no_figures:
        from hopperpin.figures.sweeps import save_sweep_figures

        written += save_sweep_figures(result, out_dir)
    if not args.quiet:
        print(result.message)
        print(f"wrote {', '.join(p.name for p in written)} to {out_dir}")
    return EXIT_OK


# --------------------------------------------------------------------------- info
def cmd_info(args: argparse.Namespace) -> int:
    """``hopperpin info``: the robot model."""
    from hopperpin.robot.model import load_model

    hopper = load_model(args.urdf)
    print(model_report(hopper))
    return EXIT_OK


def model_report(hopper: Any) -> str:
    """A readable description of a HopperModel: sizes, masses, joints and frames."""
    model = hopper.model
    lines = [
        f"model: {model.name}  ({hopper.urdf_path})",
        f"nq={hopper.nq}, nv={hopper.nv}  (q = x, z, beta, theta1, theta2, theta3)",
        f"total mass: {hopper.total_mass:.4g} kg",
        f"gravity: {hopper.gravity:.4g} m/s^2",
        "",
        "links:",
    ]
    for name, mass in hopper.link_masses.items():
        lines.append(f"  {name:<8} {mass:8.4g} kg")
    lines.append(
        f"lengths: shank l1 = {hopper.shank_length:.4g} m, thigh l2 = {hopper.thigh_length:.4g} m, "
        f"sole depth l0 = {hopper.sole_depth:.4g} m"
    )
    heel, toe = hopper.contact_points_in_foot()
    lines.append(
        f"contact points in the foot frame (x, z): heel ({heel[0]:.4g}, {heel[1]:.4g}) m, "
        f"toe ({toe[0]:.4g}, {toe[1]:.4g}) m"
    )
    lines += [
        "",
        "joints (mass: of the link after the joint):",
        f"  {'id':>2}  {'name':<12} {'type':<14} {'parent':<12} {'mass [kg]':>9}",
    ]
    names = list(model.names)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        parent = names[model.parents[jid]]
        lines.append(
            f"  {jid:>2}  {names[jid]:<12} {joint.shortname():<14} {parent:<12} "
            f"{model.inertias[jid].mass:>9.4g}"
        )
    lines += [
        "",
        "frames (placement in the frame of the joint they are on):",
        f"  {'id':>2}  {'name':<12} {'type':<12} {'on joint':<12} position [m]",
    ]
    for fid, frame in enumerate(model.frames):
        pos = frame.placement.translation
        kind = str(frame.type).rsplit(".", 1)[-1]
        lines.append(
            f"  {fid:>2}  {frame.name:<12} {kind:<12} {names[frame.parentJoint]:<12} "
            f"({pos[0]:.4g}, {pos[1]:.4g}, {pos[2]:.4g})"
        )
    return "\n".join(lines)


if __name__ == "__main__":  # pragma: no cover
    raise SystemExit(main())
