"""Every problem with a command's files and arguments is one line naming the file or the
argument, with exit status 2 and no work done (issue 25): files the TOML reader cannot take
(nested too deeply, not UTF-8), a progress bar without tqdm, an ``--out`` that cannot be
written for every command, an unreadable ``--dompc``. ``main`` closes the pyplot figures it
opens; every option's ``--help`` shows its default (issue 23)."""

import argparse
import sys
from pathlib import Path

import pytest
from hypothesis import given
from hypothesis import strategies as st

import smpc_rs
import smpc_rs.apps.cli as cli
import smpc_rs.apps.compare
import smpc_rs.apps.constrained
import smpc_rs.apps.stability_map
import smpc_rs.tuning
from smpc_rs.apps.cli import build_parser, entry_point, main
from smpc_rs.apps.config import ConfigError, load_sweep

SWEEP_FILE = """
plant = "ShipCourse"
[controller]
lam = [-0.5]
[study]
steps = 60
runs = 2
[grid]
gamma = [0.1, 0.2]
"""

TUNE_FILE = """
plant = "ShipCourse"
[controller]
lam = [-0.9]
[study]
steps = 60
runs = 2
reference = 0.2
[tune]
objective = "mean:rms_error"
trials = 2
[tune.space]
gamma = { uniform = [-0.5, 0.5] }
"""


def run_console(monkeypatch, capsys, *argv: str, status: int = 2) -> str:
    """The console script on ``argv``: asserts exit status ``status``, nothing on stdout and
    one line on stderr, which it returns (without the newline)."""
    monkeypatch.setattr(sys, "argv", ["smpc-rs", *argv])
    capsys.readouterr()
    assert entry_point() == status
    captured = capsys.readouterr()
    assert captured.out == ""
    assert captured.err.endswith("\n") and captured.err.count("\n") == 1, captured.err
    return captured.err[:-1]


def nested(kinds: list[str]) -> str:
    """A TOML value nested as ``kinds`` says, outermost first: ``[`` an array, ``{`` an inline table."""
    opening = "".join("[" if k == "[" else "{ a = " for k in kinds)
    closing = "".join("]" if k == "[" else " }" for k in reversed(kinds))
    return opening + "1" + closing


@given(st.integers(1, 3000), st.randoms(use_true_random=False))
def test_a_value_nested_at_any_depth_is_read_or_one_line(tmp_path_factory, depth, rng):
    kinds = [rng.choice("[{") for _ in range(depth)]
    path = tmp_path_factory.mktemp("deep") / "deep.toml"
    path.write_text(SWEEP_FILE.replace("[study]", f"[study]\nextra = {nested(kinds)}"))
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    err = info.value
    assert "\n" not in str(err) and err.path == str(path)
    if err.key is None:  # too deep to read
        assert err.problem == "not readable: arrays or tables nested too deeply for the TOML reader"
        assert len(kinds) > 100, "a modest depth is read"
    else:  # read: the extra key is then unknown
        assert err.key == "[study] extra"


@given(st.binary(min_size=1, max_size=8), st.integers(0, len(SWEEP_FILE)))
def test_bytes_that_are_not_utf8_are_one_line_naming_the_offset(tmp_path_factory, junk, at):
    data = SWEEP_FILE.encode()
    data = data[:at] + junk + data[at:]
    try:
        data.decode("utf-8")
        return  # valid UTF-8: another test's business
    except UnicodeDecodeError as exc:
        first_bad = exc.start
    path = tmp_path_factory.mktemp("bytes") / "bad.toml"
    path.write_bytes(data)
    with pytest.raises(ConfigError) as info:
        load_sweep(path)
    assert (info.value.key, info.value.path) == (None, str(path))
    assert info.value.problem == f"not UTF-8 text, as TOML must be: byte {data[first_bad]:#04x} at offset {first_bad}"


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_unreadable_files_through_the_console_script(tmp_path, monkeypatch, capsys, command):
    deep = tmp_path / "deep.toml"
    deep.write_text("a = " + nested(["["] * 500) + "\n")
    binary = tmp_path / "binary.toml"
    binary.write_bytes(b'plant = "Ship\xffCourse"\n')
    for path, problem in [
        (deep, "not readable: arrays or tables nested too deeply for the TOML reader"),
        (binary, "not UTF-8 text, as TOML must be: byte 0xff at offset 13"),
    ]:
        line = run_console(monkeypatch, capsys, command, str(path), "--out", str(tmp_path / "o"))
        assert line == f"smpc-rs {command}: {path}: {problem}"
    assert not (tmp_path / "o").exists()


@pytest.fixture
def no_work(monkeypatch):
    """Every command's work raises: a check that refuses must come before it."""

    def refuse(*args, **kwargs):
        raise AssertionError("work started before the arguments were checked")

    monkeypatch.setattr(cli, "example1_runs", refuse)
    monkeypatch.setattr(smpc_rs, "sweep", refuse)
    monkeypatch.setattr(smpc_rs.tuning, "tune", refuse)
    for module, name in [
        (smpc_rs.apps.compare, "write_compare"),
        (smpc_rs.apps.stability_map, "plot_stability_map"),
        (smpc_rs.apps.constrained, "write_constrained"),
    ]:
        monkeypatch.setattr(module, name, refuse)


def command_argv(command: str, tmp_path: Path) -> list[str]:
    """The arguments of ``command`` but ``--out``."""
    if command in ("sweep", "tune"):
        cfg = tmp_path / f"{command}.toml"
        cfg.write_text(SWEEP_FILE if command == "sweep" else TUNE_FILE)
        return [command, str(cfg)]
    return [command]


#: The commands writing into a directory and those writing files named by ``--out``.
DIRECTORY_COMMANDS = ["reproduce", "tune", "compare", "constrained"]
FILE_COMMANDS = ["sweep", "stability-map"]


def unwritable_outs(tmp_path: Path, directory: bool) -> list[tuple[Path, str]]:
    """``--out`` values that cannot be written and the problem each must be reported as."""
    blocker = tmp_path / "blocker"
    blocker.write_text("not a directory")
    in_the_way = f"{blocker} is a file, not a directory"
    cases = [
        (blocker / "r", in_the_way),
        (blocker / "a" / "b" / "r", in_the_way),
        # /sys refuses new entries even to root (a chmod would not stop root).
        (Path("/sys/smpc_rs_out/r"), "cannot write in /sys: "),
        (Path("/sys/r"), "cannot write in /sys: "),
    ]
    if directory:
        return [(blocker, in_the_way), *cases]
    return [(tmp_path, "is a directory; give a file name"), *cases]


@pytest.mark.parametrize("command", DIRECTORY_COMMANDS + FILE_COMMANDS)
def test_an_out_that_cannot_be_written_is_one_line_before_any_work(tmp_path, monkeypatch, capsys, no_work, command):
    argv = command_argv(command, tmp_path)
    for out, problem in unwritable_outs(tmp_path, command in DIRECTORY_COMMANDS):
        line = run_console(monkeypatch, capsys, *argv, "--out", str(out))
        assert line.startswith(f"smpc-rs {command}: --out {out}: ") and problem in line, line
        with pytest.raises(smpc_rs.ParameterError) as info:
            main([*argv, "--out", str(out)])
        assert (info.value.name, info.value.value) == ("--out", str(out))
    assert {p.name for p in tmp_path.iterdir()} <= {"blocker", "sweep.toml", "tune.toml"}, "nothing written"


@pytest.mark.parametrize("command", ["sweep", "tune"])
def test_a_progress_bar_without_tqdm_is_one_line_naming_where_it_was_asked(
    tmp_path, monkeypatch, capsys, no_work, command
):
    monkeypatch.setitem(sys.modules, "tqdm", None)
    monkeypatch.setitem(sys.modules, "tqdm.auto", None)
    argv = command_argv(command, tmp_path)
    out = str(tmp_path / "o")
    need = "a progress bar needs tqdm: pip install 'smpc_rs[progress]' (or pip install tqdm)"
    assert (
        run_console(monkeypatch, capsys, *argv, "--out", out, "--progress") == f"smpc-rs {command}: --progress: {need}"
    )
    cfg = Path(argv[1])
    cfg.write_text(cfg.read_text().replace("[study]", "[study]\nprogress = true"))
    assert (
        run_console(monkeypatch, capsys, *argv, "--out", out) == f"smpc-rs {command}: {cfg}: [study] progress: {need}"
    )
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "text, problem",
    [
        (None, "cannot read the file: No such file or directory"),
        ("{not json", "not a benchmarks/dompc_s2.py result: JSON with y, u and metrics (Expecting"),
        ('{"y": [0.1], "u": [0.0]}', "(missing 'metrics')"),
        ('{"y": [0.1], "u": [0.0], "metrics": {"settle_s": 1}}', "(missing 'overshoot_pct')"),
        ("[1, 2]", "(list indices must be integers"),
    ],
)
def test_a_dompc_result_that_cannot_be_read_is_one_line_before_any_work(tmp_path, monkeypatch, capsys, text, problem):
    monkeypatch.setattr(smpc_rs.apps.constrained, "best_one_step", no_work_here)
    dompc = tmp_path / "dompc.json"
    if text is not None:
        dompc.write_text(text)
    out = tmp_path / "o"
    line = run_console(monkeypatch, capsys, "constrained", "--out", str(out), "--dompc", str(dompc))
    assert line.startswith(f"smpc-rs constrained: dompc {dompc}: ") and problem in line, line


def no_work_here(*args, **kwargs):
    raise AssertionError("work started before --dompc was read")


def test_every_option_shows_its_default_in_help():
    parser = build_parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    shown = 0
    for name, sub in subparsers.choices.items():
        text = " ".join(sub.format_help().split())
        for action in sub._actions:
            if action.default in (None, False, argparse.SUPPRESS) or action.required:
                continue
            assert f"(default: {action.default})" in text, (name, action.dest)
            shown += 1
    assert shown >= 3  # --steps-exact, --steps-bounded, --uncertain-runs
    assert "(default: 3000)" in " ".join(subparsers.choices["reproduce"].format_help().split())


@pytest.mark.parametrize("command", ["reproduce", "sweep", "tune"])
def test_main_closes_the_figures_it_opens(tmp_path, command):
    import matplotlib.pyplot as plt

    mine = plt.figure()
    before = set(plt.get_fignums())
    argv = command_argv(command, tmp_path)
    if command == "reproduce":
        argv += ["--steps-exact", "50", "--steps-bounded", "50"]
    assert main([*argv, "--out", str(tmp_path / "o" / "r")]) == 0
    assert set(plt.get_fignums()) == before and plt.fignum_exists(mine.number), "the caller's figure stays open"


def test_a_sweep_larger_than_memory_is_one_line_with_status_1(tmp_path, monkeypatch, capsys):
    cfg = tmp_path / "big.toml"
    cfg.write_text(SWEEP_FILE.replace("runs = 2", f"runs = {10**15}"))
    line = run_console(monkeypatch, capsys, "sweep", str(cfg), "--out", str(tmp_path / "o"), status=1)
    assert line.startswith(f"smpc-rs sweep: grid points x runs = {2 * 10**15} (") and "GiB" in line
    assert not (tmp_path / "o").exists()


def test_a_warning_of_the_console_script_is_one_line(tmp_path, monkeypatch, capsys):
    import warnings

    cfg = tmp_path / "unstable.toml"
    cfg.write_text(SWEEP_FILE.replace("gamma = [0.1, 0.2]", "gamma = [0.1, 0.8]"))
    monkeypatch.setattr(sys, "argv", ["smpc-rs", "sweep", str(cfg), "--out", str(tmp_path / "o" / "r")])
    monkeypatch.setattr(warnings, "showwarning", warnings.showwarning)  # restored after the test
    capsys.readouterr()
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        assert entry_point() == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "UnstableDesignWarning" in line]
    assert len(lines) == 1 and lines[0].startswith("smpc-rs sweep: UnstableDesignWarning: sweep: 1 of 2 grid points")
    assert "gamma = 0.8 (poles -1.148, 0.3483)" in lines[0]
