"""One grammar for every command, and every `silcsim ...` line the project shows its users
parses against the real CLI."""
from __future__ import annotations

import re
import shlex
from pathlib import Path

import click
import pytest
from click.testing import CliRunner

from silcsim.cli import main

ROOT = Path(__file__).resolve().parent.parent
DEMO = str(ROOT / "configs" / "demo.yaml")


def _commands():
    ctx = click.Context(main)
    for name in main.list_commands(ctx):
        cmd = main.get_command(ctx, name)
        if cmd.hidden:
            continue
        if isinstance(cmd, click.Group):
            for sub in cmd.list_commands(ctx):
                yield f"{name} {sub}", cmd.get_command(ctx, sub)
        else:
            yield name, cmd


def test_every_command_has_an_example_and_the_same_out_and_threads():
    for name, cmd in _commands():
        assert "Example" in (cmd.help or ""), f"silcsim {name} --help has no example"
        for p in cmd.params:
            if p.name == "out":
                assert "-o" in p.opts and "--out" in p.opts, name
            if p.name == "threads":
                assert p.type.convert("0", p, None) == 0, f"{name} --threads 0"


def test_usage_errors_exit_2_and_input_errors_3(tmp_path):
    r = CliRunner().invoke(main, ["simulate", DEMO])
    assert r.exit_code == 2 and "--out" in r.output
    r = CliRunner().invoke(main, ["specimen", DEMO])
    assert r.exit_code == 2 and "--out" in r.output
    r = CliRunner().invoke(main, ["simulate", str(tmp_path / "nope.yaml"), "-o", str(tmp_path)])
    assert r.exit_code == 3


def test_bare_numbers_where_the_unit_matters_are_refused():
    r = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "1.8",
                                  "--ucs", "27.9MPa"])
    assert r.exit_code == 3 and "give the unit" in r.output
    r = CliRunner().invoke(main, ["calibrate", "invert", "--youngs-modulus", "1.8GPa",
                                  "--ucs", "27.9MPa"])
    assert r.exit_code == 0, r.output


def test_simulate_refuses_a_folder_with_another_runs_results(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "summary.parquet").write_bytes(b"x")
    r = CliRunner().invoke(main, ["simulate", DEMO, "-o", str(out), "--quiet"])
    assert r.exit_code == 3 and "--force" in r.output
    assert (out / "summary.parquet").read_bytes() == b"x"


def test_commands_that_read_results_take_the_campaign_file(tmp_path):
    camp = tmp_path / "c.yaml"
    camp.write_text(f"name: c\nbase: {DEMO}\noutput: {tmp_path / 'res'}\n")
    for cmd in (["status"], ["aggregate"], ["report"]):
        r = CliRunner().invoke(main, cmd + [str(camp)])
        assert r.exit_code == 3, (cmd, r.output)
        assert str(tmp_path / "res") in r.output and "silcsim run" in r.output, r.output


# ------------------------------------------------------------------ documented lines
_SPAN = re.compile(r"`((?:mpiexec -n \d+ )?silcsim [^`]+)`")
_CODE = re.compile(r"^(?:#)?\s{3,}(?:\$ )?((?:mpiexec -n \d+ )?silcsim [a-z].*)$")


def _documented_lines():
    """Inline code spans `silcsim ...` and code lines (indented in markdown, `#   silcsim`
    in YAML comments) of every file a user reads."""
    files = sorted(ROOT.glob("campaigns/*.yaml")) + sorted(ROOT.glob("configs/*.yaml")) + \
        sorted(ROOT.glob("docs/*.md")) + [ROOT / "README.md", ROOT / "campaigns" / "README.md"]
    for f in files:
        fenced = False
        text = re.sub(r"\\\n\s*(?:#\s*)?", " ", f.read_text())    # continued lines
        for k, line in enumerate(text.splitlines(), 1):
            if line.strip().startswith("```"):
                fenced = not fenced
                continue
            found = [m.group(1) for m in _SPAN.finditer(line)]
            m = _CODE.match(line) or (fenced and re.match(r"^\s*((?:mpiexec -n \d+ )?"
                                                          r"silcsim [a-z].*)$", line))
            if m and not found:
                found = [m.group(1).split(" # ")[0].rstrip()]
            for text in found:
                text = re.sub(r"^mpiexec -n \d+ ", "", text)
                yield f"{f.relative_to(ROOT)}:{k}", text[len("silcsim "):]


def _argv(text: str) -> list[str]:
    """A documented command line as argv: optional parts [..] dropped, 'a|b' -> a, shell
    joins (&&, |, ;) end it."""
    text = re.split(r"\s(?:&&|\|\||;|\|)\s", text)[0]
    text = re.sub(r"\[[^\]]*\]", " ", text).replace("...", " ")
    try:
        words = shlex.split(text)
    except ValueError:
        words = text.split()
    return [w.split("|")[0] if not w.startswith("-") else w for w in words]


def _check(argv: list[str]) -> None:
    ctx = main.make_context("silcsim", list(argv), resilient_parsing=True)
    name = argv[0]
    cmd = main.get_command(ctx, name)
    assert cmd is not None, f"no command {name!r}"
    rest = argv[1:]
    if isinstance(cmd, click.Group):
        sub = cmd.get_command(ctx, rest[0]) if rest else None
        assert sub is not None, f"no command {name} {rest[:1]}"
        cmd, rest = sub, rest[1:]
    try:
        cmd.make_context(name, rest)
    except (click.exceptions.MissingParameter, click.exceptions.BadParameter):
        pass        # placeholders (CONFIG.yaml, N) and files that need not exist here
    except click.UsageError as e:
        if isinstance(e, click.exceptions.NoSuchOption) or "extra argument" in str(e):
            raise


def test_the_checker_catches_a_wrong_option():
    with pytest.raises(click.exceptions.NoSuchOption):
        _check(["run", "campaigns/demo.yaml", "--slurm"])
    with pytest.raises(AssertionError):
        _check(["simulat", "x.yaml"])


def test_every_documented_command_line_parses():
    lines = list(_documented_lines())
    assert len(lines) > 30
    bad = []
    for where, text in lines:
        try:
            _check(_argv(text))
        except (click.ClickException, AssertionError) as e:
            bad.append(f"{where}: silcsim {text}  -> {e}")
    assert not bad, "\n".join(bad)
