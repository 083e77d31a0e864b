"""A fuzzer of the command line: generated input through ``hopperpin.cli.main``, in-process.

Hypothesis generates configuration files, ``--set`` strings, sweep specs, robot
descriptions (the shipped URDF's values changed) and results files (a real run's, mutated),
and each goes through the command line's entry point with its
output captured. Every example must keep the contract (:func:`check_contract`):

* the exit code is 0, 1 or 2, and no exception escapes (no traceback);
* on failure, stderr holds one line (besides ``hopperpin: warning:`` lines) under
  :data:`LIMIT` characters, with no number of hundreds of digits;
* on exit 2 nothing is written; otherwise nothing is left but the files asked for (no
  temporary file, no staging folder).

Bounded: a fixed number of examples each (:data:`EXAMPLES`), derandomized (the same
examples on every run), no deadline, every run tiny (0.01 s of simulated time, steps no
smaller than 1e-5 s). The cases the fuzzer found are kept as ``@example``\\ s.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import math
import os
import re
import tempfile
import warnings
import zipfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from hypothesis import HealthCheck, event, example, given, settings
from hypothesis import strategies as st
from hypothesis.control import currently_in_test_context

from hopperpin import cli
from hopperpin.engine.results import CHANNELS
from hopperpin.exceptions import StiffnessWarning
from hopperpin.robot.model import default_urdf_path
from hopperpin.run.scenarios import SCENARIOS, RunConfig, get_scenario

#: The longest error line accepted [characters], "hopperpin: error: " included.
LIMIT = 200
#: Examples per test (the plot test draws figures, 3-4 s each: fewer).
EXAMPLES = {"config": 300, "set": 400, "sweep": 200, "urdf": 200, "results": 300, "plot": 12}
#: ``HOPPERPIN_FUZZ_SCALE=10`` runs ten times as many examples, and ``HOPPERPIN_FUZZ_RANDOM=1``
#: new ones on every run (or those of ``pytest --hypothesis-seed=N``): a longer hunt, by hand.
SCALE = float(os.environ.get("HOPPERPIN_FUZZ_SCALE", "1"))
RANDOM = os.environ.get("HOPPERPIN_FUZZ_RANDOM", "") not in ("", "0")


def fuzz(kind: str) -> settings:
    """The settings of one fuzzer: its number of examples, derandomized, no deadline."""
    return settings(
        max_examples=max(1, round(EXAMPLES[kind] * SCALE)),
        deadline=None,
        derandomize=not RANDOM,
        database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    )


#: Warnings Python does not show by default (the command's user never sees them).
HIDDEN = (DeprecationWarning, PendingDeprecationWarning, ImportWarning, ResourceWarning)


# --------------------------------------------------------------------------- the contract
@contextlib.contextmanager
def in_fresh_folder() -> Iterator[Path]:
    """An empty temporary folder as the current folder, for one example."""
    before = os.getcwd()
    with tempfile.TemporaryDirectory() as folder:
        os.chdir(folder)
        try:
            yield Path(folder)
        finally:
            os.chdir(before)


def files_in(folder: Path) -> set[str]:
    return {p.relative_to(folder).as_posix() for p in folder.rglob("*")}


def check_contract(argv: list[str], folder: Path, outputs: set[str]) -> int:
    """Run ``hopperpin ARGV`` in ``folder`` and check the contract; its exit code.

    Args:
        argv: The arguments.
        folder: The current folder, holding the inputs (and nothing else).
        outputs: What the command may write there, folders included.
    """
    inputs = files_in(folder)
    out, err = io.StringIO(), io.StringIO()
    with (
        contextlib.redirect_stdout(out),
        contextlib.redirect_stderr(err),
        warnings.catch_warnings(record=True) as caught,
    ):
        warnings.simplefilter("always")
        code = cli.main(argv)
    lines = err.getvalue().splitlines()
    if currently_in_test_context():  # the share of each: pytest --hypothesis-show-statistics
        event(f"exit {code}")
    assert code in (0, 1, 2), (code, lines)
    assert "Traceback" not in err.getvalue()
    said = [line for line in lines if not line.startswith("hopperpin: warning: ")]
    if code == 0:
        assert said == [], said
    else:
        assert len(said) == 1, said
        assert said[0].startswith("hopperpin"), said  # "hopperpin simulate: error: ..." too
        assert len(said[0]) < LIMIT, said[0]
        assert not re.search(r"\d{20,}", said[0]), said[0]
        assert ".tmp" not in said[0], said[0]
    shown = [w for w in caught if not issubclass(w.category, (StiffnessWarning, *HIDDEN))]
    assert not shown, [f"{w.category.__name__}: {w.message}" for w in shown]
    now = files_in(folder)
    if code == 2:
        assert now == inputs, (said, now - inputs)
    else:
        assert now <= inputs | outputs, now - inputs - outputs
    return code


# --------------------------------------------------------------------------- values
NAN, INF = math.nan, math.inf
#: Numbers at the edges: zero, signs, the smallest and largest floats, 64-bit limits.
EDGES = (0, -1, 1, 0.5, -0.0, 5e-324, 1e-300, 1e300, -1e300, NAN, INF, -INF, 3, 1e-3)
EDGES += (2**63 - 1, 2**63, 2**64, -(2**63) - 1, 2**70, 10**400)
edge_numbers = st.sampled_from(EDGES)
scalars = st.one_of(
    edge_numbers,
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
    st.booleans(),
    st.text(max_size=8),
)
values = st.one_of(
    scalars,
    st.lists(scalars, max_size=7),
    st.lists(st.lists(edge_numbers, max_size=3), max_size=3),
    st.dictionaries(st.sampled_from(["force", "start", "duration", "x"]), scalars, max_size=3),
)

#: Fields whose valid values can make a run long: only edge values, or small ones.
STEP = st.one_of(edge_numbers, st.floats(min_value=1e-5, allow_infinity=True), st.text(max_size=3))
DURATION = st.one_of(edge_numbers, st.floats(max_value=0.02), st.booleans(), st.text(max_size=3))
GUARDED = {"sim.dt": STEP, "sim.duration": DURATION, "sim.control_period": STEP}

FIELDS = list(RunConfig.field_names())
ELEMENTS = ["initial.q[1]", "initial.v[9]", "pushes[0].force[0]", "ground.profile.steps[0][1]"]


def misspelt(name: str) -> st.SearchStrategy[str]:
    """``name`` with a character dropped, doubled or changed."""
    return st.integers(0, max(0, len(name) - 1)).flatmap(
        lambda i: st.sampled_from(
            [name[:i] + name[i + 1 :], name[:i] + name[i] * 2 + name[i + 1 :], name[:i] + "x"]
        )
    )


field_names = st.one_of(
    st.sampled_from(FIELDS),
    st.sampled_from(FIELDS).flatmap(misspelt),
    st.sampled_from(ELEMENTS),
    st.text(alphabet="abcdefgimnoprstu._[]0", min_size=1, max_size=20),
)


def value_for(field: str) -> st.SearchStrategy[Any]:
    return GUARDED.get(field, values)


fields_and_values = field_names.flatmap(lambda f: st.tuples(st.just(f), value_for(f)))

PAPER = get_scenario("paper")
#: Numeric fields that take any value near their own (a run of them completes or falls).
NUDGEABLE = [
    f
    for f in FIELDS
    if f not in GUARDED
    and isinstance(PAPER.value_of(f), (int, float))
    and not isinstance(PAPER.value_of(f), bool)
]


def nudged(field: str) -> st.SearchStrategy[Any]:
    """The paper's value of ``field`` scaled by 0.5 to 2 (an integer stays one)."""
    value = PAPER.value_of(field)
    scales = st.sampled_from([0.5, 0.9, 1.0, 1.1, 2.0])
    if isinstance(value, int):
        return scales.map(lambda k: max(0, round(value * k)))
    return scales.map(lambda k: value * k)


plausible = st.sampled_from(NUDGEABLE).flatmap(lambda f: st.tuples(st.just(f), nudged(f)))


# --------------------------------------------------------------------------- TOML
def toml_value(value: Any) -> str:
    """A generated value as a TOML literal (any float, any integer, inline tables)."""
    if value is None:
        return '""'  # TOML has no null
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return ("inf" if value > 0 else "-inf") if math.isinf(value) else repr(value)
    if isinstance(value, str):
        return toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    items = [(k, v) for k, v in value.items() if v is not None]  # None: the key left out
    return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in items) + "}"


def toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped, the rest as
    is (a lone surrogate, which UTF-8 cannot hold, as ``?``)."""
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        elif 0xD800 <= ord(ch) <= 0xDFFF:
            out.append("?")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_key(key: str, dotted: bool = False) -> str:
    """A key, bare if it can be (dotted: a dotted key), else quoted."""
    bare = re.fullmatch(r"[A-Za-z0-9_-]+(\.[A-Za-z0-9_-]+)*" if dotted else r"[A-Za-z0-9_-]+", key)
    return key if bare else toml_string(key)


def toml_table(pairs: list[tuple[str, Any, bool]]) -> str:
    """``key = value`` lines; each key dotted (bare) or quoted as its flag says."""
    return "".join(
        f"{toml_key(k, dotted) if dotted else toml_string(k)} = {toml_value(v)}\n"
        for k, v, dotted in pairs
    )


# --------------------------------------------------------------------------- configurations
@st.composite
def configuration_files(draw: st.DrawFn) -> bytes:
    """A configuration file: a base scenario and fields by table, or damaged bytes."""
    top = {"scenario": draw(st.sampled_from([*SCENARIOS, "paper", "bogus", 3]))}
    tables: dict[str, dict[str, Any]] = {"sim": {"duration": 0.01}}
    for field, value in draw(st.lists(st.one_of(fields_and_values, plausible), max_size=6)):
        table, dot, key = field.partition(".")
        if dot and "[" not in field:
            tables.setdefault(table, {})[key] = value
        else:
            top[field] = value
    lines = [f"{toml_key(k)} = {toml_value(v)}\n" for k, v in top.items()]
    for table, items in tables.items():
        lines.append(
            f"[{toml_key(table)}]\n" + toml_table([(k, v, True) for k, v in items.items()])
        )
    text = "".join(lines).encode("utf-8")
    damage = draw(st.sampled_from(["none"] * 6 + ["truncate", "bytes", "binary"]))
    if damage == "truncate":
        return text[: draw(st.integers(0, len(text)))]
    if damage == "bytes":
        at = draw(st.integers(0, len(text)))
        return text[:at] + draw(st.binary(min_size=1, max_size=4)) + text[at:]
    if damage == "binary":
        return draw(st.binary(max_size=64))
    return text


SIMULATE = ["--out", "o", "--no-figures", "--no-animation", "-q"]
RUN_OUTPUTS = {"o", "o/results.npz", "o/summary.json"}


@fuzz("config")
@given(text=configuration_files(), command=st.sampled_from(["simulate", "export"]))
@example(text=b"[sim]\nduration = 1e300\n", command="simulate")
@example(text=b"[sim]\nduration = 0.01\ndt = 1.0\n", command="simulate")  # a long line
@example(text=b"[sim]\nduration = 0.01\ndt = 5e-324\n", command="simulate")
@example(text=b"[sim]\nduration = 0.01\nlog_every = 18446744073709551616\n", command="simulate")
@example(
    text=b"[sim]\nduration = 0.01\n[ground.profile]\nseed = 1180591620717411303424\n",
    command="export",
)
def test_configuration_files(text: bytes, command: str) -> None:
    with in_fresh_folder() as folder:
        Path("c.toml").write_bytes(text)
        if command == "simulate":
            check_contract(["simulate", "--config", "c.toml", *SIMULATE], folder, RUN_OUTPUTS)
        else:
            check_contract(["export", "--config", "c.toml", "--mjcf", "h.xml"], folder, {"h.xml"})


# --------------------------------------------------------------------------- --set
LITERALS = ("1e-4", "nan", "inf", "-inf", "1e999", "5e-324", "true", "[1, 2]", '"x"', "{a = 1}")
LITERALS += ("", "[", "0x10", "1_000", str(2**64), "1" + "0" * 400, "-0", "1e-5", '"', "[[]]")
set_values = st.one_of(
    st.sampled_from(LITERALS),
    edge_numbers.map(toml_value),
    st.text(max_size=12),
)
set_strings = st.one_of(
    st.tuples(field_names, set_values).map(lambda fv: f"{fv[0]}={fv[1]}"),
    plausible.map(lambda fv: f"{fv[0]}={toml_value(fv[1])}"),
    st.text(max_size=16),
)


@fuzz("set")
@given(
    sets=st.lists(set_strings, min_size=1, max_size=3),
    command=st.sampled_from(["simulate", "export"]),
)
@example(sets=["sim.dt=5e-324"], command="export")
@example(sets=["sim.log_every=18446744073709551616"], command="simulate")
@example(sets=["controller.desired_sped=1"], command="simulate")
@example(sets=[f"ground.profile.steps=[[1{'0' * 400}, 0]]"], command="export")
@example(sets=[f"pushes=[{{force = [1{'0' * 400}, 0], start = 1}}]"], command="export")
def test_set_strings(sets: list[str], command: str) -> None:
    options = [word for text in sets for word in ("--set", text)]
    with in_fresh_folder() as folder:
        if command == "simulate":
            argv = ["simulate", *options, "--duration", "0.01", "--dt", "1e-4", *SIMULATE]
            check_contract(argv, folder, RUN_OUTPUTS)
        else:
            check_contract(["export", *options, "--mjcf", "h.xml"], folder, {"h.xml"})


# --------------------------------------------------------------------------- sweep specs
SWEEPABLE = [f for f in FIELDS if not isinstance(get_scenario("paper").value_of(f), tuple)]
small_lists = st.lists(scalars, min_size=0, max_size=3)
counts = st.sampled_from([0, 1, 2, -1, 1.5, True, "2", 2**64, 10**6, None])


def swept_value(mode: str, field: str) -> st.SearchStrategy[Any]:
    """A [grid], [list] or [random] entry for ``field``: values, a range or bounds."""
    number = GUARDED.get(field, st.one_of(edge_numbers, st.floats(), st.text(max_size=3)))
    if mode == "random":
        return st.fixed_dictionaries(
            {}, optional={"low": number, "high": number, "scale": st.sampled_from(["log", "x"])}
        )
    listed = st.lists(number if field in GUARDED else scalars, max_size=3)
    if mode == "list":
        return listed
    ranged = st.fixed_dictionaries(
        {}, optional={"start": number, "stop": number, "num": counts, "scale": st.just("log")}
    )
    return st.one_of(listed, ranged)


def plausible_axis(draw: st.DrawFn, mode: str, field: str) -> Any:
    """Values near the paper's for ``field``: a list, or a range or bounds around it."""
    values = draw(st.lists(nudged(field), min_size=1, max_size=3))
    if mode == "random":
        low, high = min(values), max(values)
        return {"low": low, "high": high if high > low else low + 1}
    return values


@st.composite
def plausible_sweep_specs(draw: st.DrawFn) -> str:
    """A sweep spec that runs: one table of runs of fields near their own values."""
    mode = draw(st.sampled_from(["grid", "list", "random"]))
    text = "seed = 1\n" if mode == "random" else ""
    text += "[set]\n" + toml_table([("sim.duration", 0.01, True)]) + f"[{mode}]\n"
    fields_ = draw(st.lists(st.sampled_from(NUDGEABLE), min_size=1, max_size=2, unique=True))
    if mode == "random":
        text += f"samples = {draw(st.integers(1, 3))}\n"
    axes = [(f, plausible_axis(draw, mode, f), draw(st.booleans())) for f in fields_]
    if mode == "list":
        n = min(len(v) for _, v, _ in axes)
        axes = [(f, v[:n], dotted) for f, v, dotted in axes]
    return text + toml_table(axes)


@st.composite
def sweep_specs(draw: st.DrawFn) -> str:
    """A sweep spec: settings, [set] and one (or zero, or two) tables of runs."""
    if draw(st.integers(0, 3)) == 0:
        return draw(plausible_sweep_specs())
    settings_ = draw(
        st.fixed_dictionaries(
            {},
            optional={
                "name": st.text(max_size=6),
                "scenario": st.sampled_from([*SCENARIOS, "nope"]),
                "seed": counts,
                "last_hops": counts,
                "speed_tolerance": edge_numbers,
                "multipliers": st.sampled_from([False, "yes", 1]),
                "bogus": scalars,
            },
        )
    )
    text = "".join(
        f"{toml_key(k)} = {toml_value(v)}\n" for k, v in settings_.items() if v is not None
    )
    fixed = [("sim.duration", 0.01, True)]
    fixed += [(f, v, draw(st.booleans())) for f, v in draw(st.lists(fields_and_values, max_size=2))]
    text += "[set]\n" + toml_table(fixed)
    modes = st.lists(st.sampled_from(["grid", "list", "random"]), max_size=2, unique=True)
    for mode in draw(modes):
        fields_ = draw(st.lists(st.one_of(st.sampled_from(SWEEPABLE), field_names), max_size=2))
        entries = [(f, draw(swept_value(mode, f)), draw(st.booleans())) for f in fields_]
        if entries and draw(st.booleans()):  # the same field once more, quoted
            entries.append((entries[0][0], entries[0][1], False))
        text += f"[{mode}]\n"
        if mode == "random":
            samples = draw(counts)
            text += "" if samples is None else f"samples = {toml_value(samples)}\n"
        text += toml_table(entries)
    return text


SWEEP_OUTPUTS = {"o", "o/journal.jsonl", "o/sweep.csv", "o/sweep.json"}


@fuzz("sweep")
@given(spec=sweep_specs())
@example(
    spec="[set]\nsim.duration = 0.01\n[grid]\ncontroller.desired_speed = [0.1]\n"
    '"controller.desired_speed" = [0.5]\n'
)
@example(
    spec='seed = 1\n[set]\nsim.duration = 0.01\n[random]\n"sim.dt" = {low = 1e-4, high = 2e-4}\n'
)
@example(
    spec="seed = 1180591620717411303424\n[set]\nsim.duration = 0.01\n[random]\nsamples = 1\n"
    '"controller.desired_speed" = {low = 0.1, high = 0.2}\n'
)
@example(spec='[set]\nsim.duration = 0.01\n"initial.q[1]" = [0, 0, 0, 0, 0, 1e16]\n')
@example(spec=f"speed_tolerance = 1{'0' * 400}\n[set]\nsim.duration = 0.01\n")
@example(spec='[set]\nsim.duration = 0.01\n"0000000" = [0, 0, 0, 1.3407807929858133e+154]\n')
@example(spec='[set]\nsim.duration = 0.01\n"0" = [0, 0, 0, 0, 0, 9223372036854775807, 1e16]\n')
def test_sweep_specs(spec: str) -> None:
    with in_fresh_folder() as folder:
        Path("s.toml").write_text(spec, encoding="utf-8")
        argv = ["sweep", "s.toml", "--workers", "0", "--out", "o", "--no-figures", "-q"]
        check_contract(argv, folder, SWEEP_OUTPUTS)


# --------------------------------------------------------------------------- robot descriptions
URDF = default_urdf_path().read_text(encoding="utf-8")
#: Every attribute value of the shipped URDF, as (start, end) of its text.
ATTRIBUTES = [m.span(1) for m in re.finditer(r'="([^"]*)"', URDF)]
URDF_VALUES = ("nan", "inf", "-inf", "1e400", "-1", "0", "-0", "1e-300", "1e300", "", "abc")
URDF_VALUES += ("nan 0 0", "1e300 0 0", "0 0", "1 2 3 4", "0 1e-300 0", "-0.5", "3.1416 0 0")
urdf_recipes = st.lists(
    st.tuples(st.integers(0, len(ATTRIBUTES) - 1), st.sampled_from(URDF_VALUES)),
    min_size=1,
    max_size=3,
)


def mutated_urdf(recipe: list[tuple[int, str]]) -> str:
    """The shipped URDF with the attribute values ``recipe`` names replaced."""
    text = URDF
    for index, value in sorted(recipe, reverse=True):  # from the end: the spans hold
        start, end = ATTRIBUTES[index]
        text = text[:start] + value + text[end:]
    return text


@fuzz("urdf")
@given(recipe=urdf_recipes, command=st.sampled_from(["info", "export"]))
def test_robot_descriptions(recipe: list[tuple[int, str]], command: str) -> None:
    with in_fresh_folder() as folder:
        Path("h.urdf").write_text(mutated_urdf(recipe), encoding="utf-8")
        if command == "info":
            check_contract(["info", "--urdf", "h.urdf"], folder, set())
        else:
            argv = ["export", "--urdf", "h.urdf", "--mjcf", "h.xml"]
            check_contract(argv, folder, {"h.xml"})


# --------------------------------------------------------------------------- results files
@functools.cache
def base_results() -> bytes:
    """A short drop's results file (0.05 s, 51 samples), as bytes."""
    with in_fresh_folder():
        cfg = get_scenario("drop").with_overrides({"sim.duration": 0.05})
        cfg.run().save("r.npz")
        return Path("r.npz").read_bytes()


def _contents(raw: bytes) -> dict[str, np.ndarray]:
    with np.load(io.BytesIO(raw)) as npz:
        return {k: npz[k] for k in npz.files}


FILL = (NAN, INF, -INF, 0.0, 1e300, -1.0, 99, 127, -128)
CHANGES = ("fill", "reverse", "cut", "dtype", "shape", "drop", "one")
DTYPES = ("f4", "i8", "U3", "?")
KEYS = (*CHANNELS, "format_version", "status", "message", "record", "events", "hops", "extra")

#: A change to a results file, as a small tuple (it is the example hypothesis shows):
#: ("truncate", at), ("flip", at, mask), ("record", group, key, value) or
#: ("entry", key, change, fill or length or dtype, which sample).
recipes = st.one_of(
    st.tuples(st.just("truncate"), st.integers(0, 10**6)),
    st.tuples(st.just("flip"), st.integers(0, 10**6), st.integers(1, 255)),
    st.tuples(
        st.just("record"), st.sampled_from(["sim", "ground", "top"]), st.integers(0, 30), values
    ),
    st.tuples(
        st.just("entry"),
        st.sampled_from(KEYS),
        st.sampled_from(CHANGES),
        st.one_of(st.sampled_from(FILL), st.integers(0, 60), st.sampled_from(DTYPES)),
        st.sampled_from(["all", "first", "last"]),
    ),
)


def apply_recipe(raw: bytes, recipe: tuple[Any, ...]) -> bytes:
    """``raw``, a results file, changed as ``recipe`` says (see :data:`recipes`)."""
    how = recipe[0]
    if how == "truncate":
        return raw[: recipe[1] % len(raw)]
    if how == "flip":
        at = recipe[1] % len(raw)
        return raw[:at] + bytes([raw[at] ^ recipe[2]]) + raw[at + 1 :]
    d = _contents(raw)
    if how == "record":
        _, group, index, value = recipe
        record = json.loads(str(d["record"]))
        target = record if group == "top" else record[group]
        target[sorted(target)[index % len(target)]] = value
        d["record"] = np.array(json.dumps(record))
    else:
        _, key, change, arg, which = recipe
        arr = d.get(key, np.zeros(3))
        if change == "fill" and arr.ndim and arr.dtype.kind in "fiu" and arg in FILL:
            arr = arr.copy()
            with np.errstate(invalid="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")
                arr[{"all": slice(None), "first": 0, "last": -1}[which]] = np.array(arg).astype(
                    arr.dtype
                )
        elif change == "reverse" and arr.ndim:
            arr = arr[::-1].copy()
        elif change == "cut" and arr.ndim and isinstance(arg, int):
            arr = arr[: arg % (len(arr) + 1)]
        elif change == "dtype" and arg in DTYPES:
            arr = np.zeros(arr.shape, dtype=arg)
        elif change == "shape":
            arr = np.zeros((2, 3, 4))
        elif change == "one":
            for k in [k for k in d if k in CHANNELS]:
                d[k] = d[k][:1]
            arr = d.get(key, arr)
        d[key] = arr
        if change == "drop":
            del d[key]
    buffer = io.BytesIO()
    np.savez(buffer, **d)
    return buffer.getvalue()


FPS = st.sampled_from(["30", "1e9", "0", "-1", "nan", "inf", "1e-300", "5", "1e18", "1e308"])


@fuzz("results")
@given(recipe=recipes, fps=FPS)
@example(recipe=("entry", "t", "fill", NAN, "all"), fps="30")
@example(recipe=("entry", "t", "fill", INF, "last"), fps="30")
@example(recipe=("entry", "t", "reverse", 0, "all"), fps="30")
@example(recipe=("entry", "t", "cut", 0, "all"), fps="30")
@example(recipe=("entry", "q", "fill", NAN, "all"), fps="30")
@example(recipe=("entry", "phase", "fill", 99, "all"), fps="30")
@example(recipe=("record", "top", 17, -1), fps="30")  # the URDF's path an integer
@example(recipe=("entry", "t", "one", 0, "all"), fps="1e308")  # one frame at 1e308 fps
@example(recipe=("flip", 27, 1), fps="30")  # zipfile's error quoted the damaged header
@example(recipe=("entry", "hip", "fill", 1e300, "all"), fps="30")  # 1e301 ground ticks
@example(recipe=("entry", "contact_force", "fill", 1e300, "all"), fps="30")  # overflow warned
def test_results_files_replayed(recipe: tuple[Any, ...], fps: str) -> None:
    raw = base_results()
    with in_fresh_folder() as folder:
        Path("r.npz").write_bytes(apply_recipe(raw, recipe))
        argv = ["animate", "r.npz", "--html", "r.html", "--fps", fps]
        check_contract(argv, folder, {"r.html"})


@fuzz("plot")
@given(recipe=recipes)
@example(recipe=("entry", "t", "fill", NAN, "all"))
@example(recipe=("entry", "t", "fill", INF, "last"))
@example(recipe=("entry", "t", "cut", 0, "all"))
@example(recipe=("entry", "q", "fill", 1e300, "last"))  # valid, and drawn: an extreme value
@example(recipe=("entry", "t", "one", 0, "all"))  # one sample: one point in each figure
def test_results_files_plotted(recipe: tuple[Any, ...]) -> None:
    from hopperpin.figures.paper import FIGURES

    raw = base_results()
    with in_fresh_folder() as folder:
        Path("r.npz").write_bytes(apply_recipe(raw, recipe))
        outputs = {"f"} | {f"f/{stem}.png" for stem in FIGURES}
        check_contract(["plot", "r.npz", "--out", "f", "--format", "png"], folder, outputs)


def test_the_fuzzers_base_results_are_valid() -> None:
    """The mutations start from a file every command takes."""
    with in_fresh_folder() as folder:
        Path("r.npz").write_bytes(base_results())
        assert check_contract(["animate", "r.npz", "--html", "r.html"], folder, {"r.html"}) == 0
        with zipfile.ZipFile("r.npz") as archive:
            assert "t.npy" in archive.namelist()
