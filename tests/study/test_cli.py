"""One command line: every command's module gives its options and its body, only the
chosen one is imported, and a usage error is argparse's (exit 2, message on stderr)."""

from __future__ import annotations

import importlib
import subprocess
import sys

import pytest

from softland.study import cli


@pytest.mark.parametrize("name", sorted(cli.COMMANDS))
def test_every_command_resolves_to_its_options_and_body(name, capsys):
    module = importlib.import_module(cli.COMMANDS[name][0])
    assert callable(module.add_arguments) and callable(module.command)
    with pytest.raises(SystemExit) as exit_:
        cli.main([name, "--help"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.startswith(f"usage: python -m softland.study {name}")


def test_no_or_an_unknown_command_is_a_usage_error(capsys):
    for argv in ([], ["figures"]):
        with pytest.raises(SystemExit) as exit_:
            cli.main(argv)
        assert exit_.value.code == 2 and "command" in capsys.readouterr().err


def test_the_top_level_help_imports_no_command():
    """``--help`` lists the commands without importing any of them (dask, psy-taliro)."""
    code = ("import sys\nfrom softland.study import cli\n"
            "try:\n    cli.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in sys.modules if m.startswith('softland.study.')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert "design" in out and "softland.study.atlas" not in out.splitlines()[-1]
    assert "softland.study.design" not in out.splitlines()[-1]


def test_a_body_s_usage_error_exits_2_with_its_message(capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["atlas", "--refresh-within", "60"])
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "--refresh-within: only with --refresh" in err
    assert err.startswith("usage: python -m softland.study atlas")
