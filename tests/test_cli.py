"""`sweep --help` and every subcommand's --help explain themselves."""

import shlex
import subprocess
import sys

import pytest

from launcher.cli import COMMANDS, main


def test_top_level_help_lists_every_command(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    for name in COMMANDS:
        assert name in out


@pytest.mark.parametrize("name", sorted(COMMANDS))
def test_subcommand_help(name, capsys):
    with pytest.raises(SystemExit) as e:
        main([name, "--help"])
    assert e.value.code == 0
    out = capsys.readouterr().out
    assert f"sweep {name}" in out and "--" in out


def test_unknown_command_is_an_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["tyo"])
    assert e.value.code == 2
    assert "invalid choice" in capsys.readouterr().err


def test_console_script_is_installed():
    out = subprocess.run([sys.executable, "-m", "launcher.cli", "--help"], capture_output=True, text=True)
    assert out.returncode == 0 and "toy" in out.stdout


# ----------------------------------------------------------------------------- one package of commands
def test_every_command_is_a_module_of_launcher_commands():
    import importlib
    from launcher.cli import PACKAGE

    assert PACKAGE == "launcher.commands"
    for name in COMMANDS:
        module = importlib.import_module(f"{PACKAGE}.{name}")
        assert callable(module.add_arguments) and callable(module.main), name
        assert module.__doc__, name  # the description of `sweep NAME --help`


def test_help_imports_only_what_the_command_needs():
    """`sweep --help` imports no command; the --help of every command but `toy` (whose defaults
    are the toy module's, which draws with torch) imports no torch; `sweep report` imports no
    training code and no torch (analysis reads only run files)."""
    code = """if True:
        import argparse, importlib, sys
        from launcher.cli import COMMANDS, PACKAGE, main
        try:
            main(["--help"])
        except SystemExit:
            pass
        loaded = sorted(m for m in sys.modules if m.startswith(PACKAGE + "."))
        assert not loaded, loaded
        for name in COMMANDS:
            if name == "toy":
                continue
            p = argparse.ArgumentParser(prog=f"sweep {name}")
            importlib.import_module(f"{PACKAGE}.{name}").add_arguments(p)
            p.format_help()
            assert "torch" not in sys.modules, name
        assert main(["report", "no-such-results-folder"]) == 2    # all that report imports, analysis included
        assert "analysis.report" in sys.modules and "torch" not in sys.modules
        assert not [m for m in sys.modules if m in ("agents.train", "agents.sac", "launcher.local")]
        print("ok")
    """
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.strip().endswith("ok"), out.stderr


# ----------------------------------------------------------------------------- --wait and --timeout
def _parser(name):
    import argparse
    import importlib
    from launcher.cli import PACKAGE

    p = argparse.ArgumentParser(prog=f"sweep {name}")
    importlib.import_module(f"{PACKAGE}.{name}").add_arguments(p)
    return p


def test_wait_is_a_switch_wherever_it_is_an_option():
    with_wait = []
    for name in COMMANDS:
        for action in _parser(name)._actions:
            if "--wait" in action.option_strings:
                with_wait.append(name)
                assert action.nargs == 0 and action.default is False, name  # a switch: wait until done
    assert sorted(with_wait) == ["run", "tune"]


@pytest.mark.parametrize("name", ["run", "tune"])
@pytest.mark.parametrize("file, results", [("s.toml", "results"), ("my sweeps/s.toml", "out/my results")])
def test_the_command_printed_to_continue_a_sweep_names_the_same_sweep(name, file, results):
    from launcher.commands import same_sweep

    given = [file, "--results", results, "--set", "grid.seeds=[1, 2]", "--set", "base.tag='a b'"]
    args = _parser(name).parse_args(given)
    again = f"sweep {name}{same_sweep(args)}"  # as `sweep run` prints it to continue
    words = shlex.split(again)
    assert ("--results" in words) == (results != "results")  # the default is left out
    back = _parser(name).parse_args(words[2:])
    assert (back.file, back.results, back.overrides) == (args.file, args.results, args.overrides)


def test_cancel_waits_for_a_local_sweep_at_most_timeout_seconds(tmp_path, monkeypatch, capsys):
    import launcher.api

    seen = []
    monkeypatch.setattr(launcher.api, "cancel", lambda sweep, results, wait_s: seen.append(wait_s) or [])
    path = tmp_path / "c.toml"
    path.write_text('name = "c"\n[base]\npreset = "grid"\n[grid]\nseeds = 1\n')
    assert main(["cancel", str(path), "--results", str(tmp_path / "r"), "--timeout", "7.5"]) == 0
    assert main(["cancel", str(path), "--results", str(tmp_path / "r")]) == 0
    assert seen == [7.5, 60.0] and "nothing is running" in capsys.readouterr().out
    assert main(["cancel", str(path), "--timeout=-1"]) == 2 and seen == [7.5, 60.0]
    assert capsys.readouterr().err.strip() == "sweep cancel: --timeout -1: the seconds to wait must be >= 0"
    with pytest.raises(SystemExit) as e:  # the old spelling of the seconds
        main(["cancel", str(path), "--wait", "5"])
    assert e.value.code == 2


# ----------------------------------------------------------------------------- sweep train's defaults
def test_train_help_shows_the_default_presets_values():
    lines = {a.option_strings[-1]: a.help for a in _parser("train")._actions}
    assert "default: laptop" in lines["--preset"]
    epochs = (
        "default: 1500 (--preset laptop; grid: 1000; study: 1000, for ant and humanoid 250; study2: 1000, for ant and "
        "humanoid 250; study3: 1000, for ant and humanoid 400; thesis: 1000)"
    )
    assert epochs in lines["--epochs"]  # laptop's, then each other preset's with its MuJoCo entries
    # an entry equal to its preset's own value is not repeated (study's 128-128 for Ant)
    assert (
        "default: 256 256 (--preset laptop; grid: 64 64; study: 128 128; study2: 128 128; study3: 128 128; thesis: 512 256)"
        in lines["--hidden"]
    )
    # study2's tau is Cartpole's; its MuJoCo entries keep study's (SB3's) 0.005
    assert "study: 0.005; study2: 0.02, for ant and humanoid 0.005;" in lines["--tau"]
    assert (
        "default: 32 (--preset laptop; grid: 32; study: 32, for ant and humanoid 4; study2: 32, for ant and humanoid 4; "
        "study3: 32, for ant and humanoid 4; thesis: 512, for ant and humanoid 4096)" in lines["--num-envs"]
    )
    assert lines["--gamma"] == "default: 0.99"  # the same in every preset
    assert "(thesis)" not in lines["--gamma"] and "(thesis)" not in lines["--epochs"]
    assert lines["--env"] == "default: cartpole" and lines["--keep-checkpoint"] == "default: false"
