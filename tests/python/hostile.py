"""What the property suites (``test_properties_*.py``) share: hostile values of every kind,
numpy arrays in every layout numpy can hand over, the contract every call must keep, and
the per-entry-point count of generated cases (reported at the end of the run, and checked
against ``MIN_CASES`` by ``conftest.py``).

The contract (issue #16): a call either succeeds with finite results consistent with the
oracle, or raises a ``TypeError``/``ValueError`` whose message names one of the arguments
made hostile; never a crash, a hang, a ``PanicException``, an ``InternalError`` or another
call's exception. A ``MemoryError`` is allowed only for a hostile size.
"""

from __future__ import annotations

import atexit
import collections
import functools
import itertools
import math
import os
import re
import shutil
import tempfile
from decimal import Decimal
from fractions import Fraction
from typing import Any, Callable, Optional

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from smpc_rs.exceptions import ArgumentTypeError, SmpcError

#: Generated cases per entry point, counted as the tests run.
CASES: collections.Counter = collections.Counter()
#: The fewest cases an entry point must get in a full run of the suites (scaled by SCALE).
MIN_CASES = 2000
#: ``SMPC_PROPERTY_SCALE=10`` runs ten times the cases (the long run recorded in docs/reliability.md).
SCALE = float(os.environ.get("SMPC_PROPERTY_SCALE", "1"))


def examples(n: int) -> int:
    """``n`` examples, scaled for a long run."""
    return max(1, int(n * SCALE))


def counted(entry: str) -> Callable:
    """Counts every generated case of the decorated test as a case of ``entry`` (put it
    under ``@given``)."""

    def wrap(test: Callable) -> Callable:
        @functools.wraps(test)
        def run(*args: Any, **kwargs: Any) -> Any:
            CASES[entry] += 1
            return test(*args, **kwargs)

        run.property_entry = entry  # type: ignore[attr-defined]
        return run

    return wrap


def property_test(entry: str, cases: int, *strategies: st.SearchStrategy) -> Callable:
    """The decorators of a property test: ``@given(*strategies)``, ``examples(cases)``
    examples (the profile's other settings are ``conftest.py``'s), each ``counted`` as a
    case of ``entry``."""

    def wrap(test: Callable) -> Callable:
        return given(*strategies)(settings(max_examples=examples(cases))(counted(entry)(test)))

    return wrap


# ---------------------------------------------------------------------------------------
# Hostile scalars


#: Floats at the edges: NaN, infinities, signed zeros, subnormals, the largest doubles.
EDGE_FLOATS = [
    math.nan,
    math.inf,
    -math.inf,
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    2.2250738585072014e-308,
    1e-300,
    1e300,
    -1e300,
    1.7976931348623157e308,
    -1.7976931348623157e308,
    2.0**53,
    2.0**63,
    2.0**64,
    -1e16,
]
#: Integers beyond 64 bits or the float range.
HUGE_INTS = [2**53 + 1, 2**63 - 1, 2**63, 2**64 - 1, 2**64, -(2**63) - 1, 10**30, 10**400, -(10**400)]
#: Objects that are not numbers (for a numeric argument) or not arrays of them.
NOT_NUMBERS = [
    None,
    True,
    False,
    np.True_,
    "0.1",
    "",
    "nan",
    b"1",
    1j,
    np.complex128(1 + 1j),
    Decimal("0.1"),
    [],
    {},
    {"a": 1.0},
    {1.0},
    object(),
    np.datetime64("2020-01-01"),
    print,
]


def seeds() -> st.SearchStrategy[np.random.Generator]:
    """The source of a case's values: hypothesis draws (and reproduces) the seed, a numpy
    generator draws the values from it (drawing every value through hypothesis costs
    about 0.3 ms a value here, too slow for thousands of cases of dozens of values each)."""
    return st.integers(0, 2**64 - 1).map(np.random.default_rng)


def pick(rng: np.random.Generator, options: Any) -> Any:
    """One of ``options``, uniformly."""
    return options[int(rng.integers(len(options)))]


def any_float(rng: np.random.Generator) -> float:
    """Any double, edges included (half the time an edge, else any bit pattern)."""
    if rng.random() < 0.5:
        return pick(rng, EDGE_FLOATS)
    return float(np.frombuffer(rng.bytes(8), dtype=np.float64)[0])


def hostile_number(rng: np.random.Generator) -> Any:
    """A value where a real number belongs: an edge float, a huge int, or no number at all."""
    return pick(rng, (EDGE_FLOATS, HUGE_INTS, NOT_NUMBERS)[int(rng.integers(3))])


#: Values where a count or an index belongs, none of them one.
NOT_COUNTS = [0, -1, -(2**63), 2**63, 2**64, 2**64 - 1, 10**400, 1.0, 2.5, math.nan, np.float64(3.0), np.array([3])]


def hostile_integer(rng: np.random.Generator) -> Any:
    """A value where a count or an index belongs."""
    return pick(rng, NOT_COUNTS if rng.random() < 0.6 else NOT_NUMBERS)


def number_as(rng: np.random.Generator, x: float) -> Any:
    """The real number ``x`` as one of the types a user may hold it in: a float, a numpy
    float64 or float32 (when exact), an int or a numpy int (when integral), a ``Fraction``,
    or a 0-d numpy array."""
    kinds = ["float", "float", "float64", "0-d"]
    if math.isfinite(x):
        kinds.append("Fraction")
        if float(np.float32(x)) == x:
            kinds.append("float32")
        if x == int(x) and abs(x) < 2**62:
            kinds += ["int", "int64"]
    kind = pick(rng, kinds)
    return {
        "float": lambda: float(x),
        "float64": lambda: np.float64(x),
        "0-d": lambda: np.array(x),
        "Fraction": lambda: Fraction(x),
        "float32": lambda: np.float32(x),
        "int": lambda: int(x),
        "int64": lambda: np.int64(int(x)),
    }[kind]()


# ---------------------------------------------------------------------------------------
# Arrays in every layout

_MEMMAP_DIR: Optional[str] = None


def _memmap_dir() -> str:
    global _MEMMAP_DIR
    if _MEMMAP_DIR is None:
        _MEMMAP_DIR = tempfile.mkdtemp(prefix="smpc_props_")
        atexit.register(shutil.rmtree, _MEMMAP_DIR, True)
    return _MEMMAP_DIR


_MEMMAPS = itertools.count()


def memmap_of(values: np.ndarray) -> np.memmap:
    """``values`` in a memory-mapped file (unlinked at once: the mapping stays valid)."""
    path = os.path.join(_memmap_dir(), f"m{next(_MEMMAPS)}.f8")
    m = np.memmap(path, dtype=np.float64, mode="w+", shape=values.shape)
    m[...] = values
    os.unlink(path)
    return m


def unaligned_of(values: np.ndarray) -> np.ndarray:
    """``values`` as a float64 array whose data is not 8-byte aligned."""
    buf = np.zeros(values.size * 8 + 1, dtype=np.uint8)
    out = buf[1:].view(np.float64).reshape(values.shape)
    out[...] = values
    return out


#: The layouts ``in_layout`` draws from.
LAYOUTS = (
    "list",
    "tuple",
    "float64",
    "float32",
    "float16",
    "longdouble",
    "int64",
    "int8",
    "uint16",
    "big-endian",
    "strided",
    "reversed",
    "read-only",
    "F-order column",
    "object",
    "memory-mapped",
    "unaligned",
)


def in_layout(rng: np.random.Generator, values: Any) -> Any:
    """The 1-D float64 ``values`` handed over in one of ``LAYOUTS`` (integer dtypes only for
    integral values, narrow floats only where they hold the values). The caller reads what
    was meant back with ``np.asarray(array, dtype=float)``."""
    a = np.asarray(values, dtype=np.float64)
    options = ["list", "tuple", "float64", "big-endian", "strided", "reversed", "read-only"]
    options += ["F-order column", "object", "longdouble", "unaligned"] + ["memory-mapped"] * (a.size > 0)
    if np.all(np.isfinite(a)) and np.all(a == np.round(a)):
        if np.all(np.abs(a) < 2**62):
            options.append("int64")
        if np.all((a >= -128) & (a <= 127)):
            options.append("int8")
        if np.all((a >= 0) & (a <= 65535)):
            options.append("uint16")
    with np.errstate(all="ignore"):
        if np.array_equal(a.astype(np.float32), a, equal_nan=True):
            options.append("float32")
        if np.array_equal(a.astype(np.float16), a, equal_nan=True):
            options.append("float16")
    layout = pick(rng, options)
    if layout == "list":
        return a.tolist()
    if layout == "tuple":
        return tuple(a.tolist())
    if layout == "big-endian":
        return a.astype(">f8")
    if layout == "strided":
        wide = np.zeros(2 * a.size)
        wide[::2] = a
        return wide[::2]
    if layout == "reversed":
        return a[::-1].copy()[::-1]
    if layout == "read-only":
        ro = a.copy()
        ro.setflags(write=False)
        return ro
    if layout == "F-order column":
        return np.asfortranarray(np.stack([a, a], axis=1))[:, 0]
    if layout == "object":
        return np.array(a.tolist(), dtype=object)
    if layout == "memory-mapped":
        return memmap_of(a)
    if layout == "unaligned":
        return unaligned_of(a)
    dtype = {
        "float64": np.float64,
        "float32": np.float32,
        "float16": np.float16,
        "longdouble": np.longdouble,
        "int64": np.int64,
        "int8": np.int8,
        "uint16": np.uint16,
    }[layout]
    return a.astype(dtype)


def in_layout_2d(rng: np.random.Generator, matrix: Any) -> Any:
    """The 2-D float64 ``matrix`` as nested lists or a numpy array in C or F order, strided,
    big-endian, read-only, unaligned, or of a narrower dtype that holds it."""
    a = np.asarray(matrix, dtype=np.float64)
    options = ["lists", "C", "F", "strided", "big-endian", "read-only", "unaligned", "object"]
    if np.all(np.isfinite(a)) and np.all(a == np.round(a)) and np.all(np.abs(a) < 2**62):
        options.append("int64")
    if np.array_equal(a.astype(np.float32), a):
        options.append("float32")
    layout = pick(rng, options)
    if layout == "lists":
        return a.tolist()
    if layout == "F":
        return np.asfortranarray(a)
    if layout == "strided":
        wide = np.zeros((a.shape[0], 2 * a.shape[1]))
        wide[:, ::2] = a
        return wide[:, ::2]
    if layout == "big-endian":
        return a.astype(">f8")
    if layout == "read-only":
        ro = a.copy()
        ro.setflags(write=False)
        return ro
    if layout == "unaligned":
        return unaligned_of(a)
    if layout == "object":
        return np.array(a.tolist(), dtype=object)
    return a.astype({"C": np.float64, "int64": np.int64, "float32": np.float32}[layout])


def hostile_array(rng: np.random.Generator, length: int) -> Any:
    """What a 1-D float array of ``length`` entries may be handed instead: wrong dtypes
    (bool, complex, strings, bytes, objects, dates, records), wrong shapes (0-d, 2-D, empty,
    one too short), NaN/inf/huge entries, and no array at all."""
    n = max(length, 1)
    if rng.random() < 0.25:
        values = np.array([any_float(rng) for _ in range(n)])
        if np.all(np.isfinite(values)):
            values[int(rng.integers(n))] = pick(rng, [math.nan, math.inf, -math.inf])
        return in_layout(rng, values)
    make = pick(
        rng,
        [
            lambda: np.zeros(n, dtype=bool),
            lambda: np.zeros(n, dtype=complex),
            lambda: np.full(n, 0.1 + 1e-3j),
            lambda: np.array(["0.1"] * n),
            lambda: np.array([b"1"] * n),
            lambda: np.array(["0.1"] * n, dtype=object),
            lambda: np.array([None] * n, dtype=object),
            lambda: np.array([0.1] * (n - 1) + [None], dtype=object),
            lambda: np.zeros(n, dtype="datetime64[s]"),
            lambda: np.zeros(n, dtype=[("a", "f8")]),
            lambda: [True] * n,
            lambda: [0.1] * (n - 1) + [True],
            lambda: ["0.1"] * n,
            lambda: [0.1] * (n - 1) + ["x"],
            lambda: [[0.1]] * n,
            lambda: [0.1] * (n - 1) + [[0.1]],
            lambda: np.zeros((n, 1)),
            lambda: np.zeros((1, n)),
            lambda: np.zeros((2, n)),
            lambda: np.array(0.1),
            lambda: np.zeros(0),
            lambda: [],
            lambda: np.zeros(n - 1),
            lambda: "0.1" * n,
            lambda: {"a": 0.1},
            lambda: (x for x in [0.1] * n),
            lambda: None,
            lambda: [10**400] * n,
        ],
    )
    return make()


# ---------------------------------------------------------------------------------------
# The contract


def names_one_of(message: str, names: set[str]) -> bool:
    """``message`` mentions one of ``names`` as a word (``record[0]`` names ``record``)."""
    return any(re.search(rf"(?<![A-Za-z0-9_]){re.escape(n)}(?![A-Za-z0-9_])", message) for n in names)


class Rejected:
    """A call that raised as the contract allows: ``error`` is the exception."""

    def __init__(self, error: BaseException) -> None:
        self.error = error


def outcome(call: Callable[[], Any], hostile: set[str], sizes: frozenset = frozenset(), own: bool = False) -> Any:
    """Runs ``call``; returns its result, or ``Rejected`` if it raised a ``TypeError`` or
    ``ValueError`` naming one of the ``hostile`` arguments (or a ``MemoryError`` for one of
    the hostile ``sizes``). Anything else fails the test: an exception of another class, an
    error naming no hostile argument, an error for a call with nothing hostile, a message
    longer than 1000 characters; with ``own``, also a ``TypeError``/``ValueError`` that is not
    one of the package's (``SmpcError``, ``ArgumentTypeError``): a bare one from NumPy,
    SymPy or pyo3."""
    try:
        return call()
    except (TypeError, ValueError) as exc:
        message = str(exc)
        assert hostile, f"a call with valid arguments raised {type(exc).__name__}: {message}"
        if own:
            assert isinstance(exc, (SmpcError, ArgumentTypeError)), f"a bare {type(exc).__name__}: {message}"
        assert names_one_of(message, hostile), f"{type(exc).__name__} names none of {sorted(hostile)}: {message}"
        assert len(message) < 1000, f"a message of {len(message)} characters: {message[:200]}..."
        return Rejected(exc)
    except MemoryError as exc:
        assert hostile & sizes, f"MemoryError without a hostile size ({sorted(hostile)}): {exc}"
        return Rejected(exc)


def finite_before(series: np.ndarray, k: int) -> bool:
    """Every entry of ``series`` before step ``k`` is finite."""
    return bool(np.all(np.isfinite(series[:k])))


def check_trajectory(res: Any, steps: int, r: int, m: int) -> int:
    """The invariants of a recorded run: shapes; finite entries before the divergence step,
    NaN from it on; a known reason. Returns the number of valid steps."""
    for name in ("y", "u", "s", "s_bar", "y_ref", "d"):
        assert getattr(res, name).shape == (steps,), name
    assert res.x.shape == (steps, r) and res.eta.shape == (steps, m)
    assert np.all(np.isfinite(res.y_ref)) and np.all(np.isfinite(res.d))
    valid = steps if res.diverged_at is None else res.diverged_at
    assert res.diverged == (res.diverged_at is not None) == (res.diverged_reason is not None)
    assert 0 <= valid <= steps
    for name in ("y", "u", "s", "s_bar", "x", "eta"):
        series = getattr(res, name)
        assert finite_before(series, valid), f"{name} is not finite before step {valid}"
        assert np.all(np.isnan(series[valid:])), f"{name} is not NaN from the divergence step {valid} on"
    np.testing.assert_array_equal(res.y[:valid], res.x[:valid, 0])
    return valid
