"""`import rpsa` checks the mujoco and gymnasium it uses: a mismatch is an
ImportError that names the fix."""

from __future__ import annotations

import os
import subprocess
import sys


def import_rpsa(prelude: str = "", **env) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", prelude + "\nimport rpsa"], capture_output=True,
                          text=True, env={**os.environ, **env})


def test_imports_cleanly():
    p = import_rpsa()
    assert p.returncode == 0, p.stderr


def test_other_mujoco_version_names_the_fix():
    fake = ("import importlib.metadata as m\n_v = m.version\n"
            "m.version = lambda n: '3.2.7' if n == 'mujoco' else _v(n)")
    p = import_rpsa(fake)
    assert p.returncode != 0
    assert "ImportError" in p.stderr and "mujoco 3.2.7 is installed" in p.stderr
    assert "pip install mujoco==3.17.0" in p.stderr


def test_other_gymnasium_version_names_the_fix():
    fake = ("import importlib.metadata as m\n_v = m.version\n"
            "m.version = lambda n: '1.0.0' if n == 'gymnasium' else _v(n)")
    env = {k: v for k, v in os.environ.items() if k != "RPSA_ASSETS_DIR"}
    p = subprocess.run([sys.executable, "-c", fake + "\nimport rpsa"], capture_output=True,
                       text=True, env=env)
    assert p.returncode != 0 and "pip install gymnasium==1.4.0" in p.stderr, p.stderr


def test_missing_assets_name_the_fix(tmp_path):
    p = import_rpsa(RPSA_ASSETS_DIR=str(tmp_path))
    assert p.returncode != 0
    assert "ImportError" in p.stderr and "is missing" in p.stderr
    assert "gymnasium==1.4.0" in p.stderr and "RPSA_ASSETS_DIR" in p.stderr


def console_script() -> str:
    """The `rpsa` command `pip install` put beside this interpreter."""
    path = os.path.join(os.path.dirname(sys.executable), "rpsa")
    assert os.access(path, os.X_OK), f"pip install did not put the rpsa command at {path}"
    return path


def test_pip_install_puts_the_cli_on_path():
    p = subprocess.run([console_script(), "--version"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    import rpsa

    assert p.stdout.strip() == f"rpsa {rpsa.__version__}"
    # A usage error is the CLI's, exit status 2, naming the flag.
    p = subprocess.run([console_script(), "train", "--stepz", "5"], capture_output=True,
                       text=True)
    assert p.returncode == 2 and "--stepz" in p.stderr, p.stderr


def test_the_console_script_is_the_cli(tmp_path):
    """The installed command writes the run directory of the workspace's
    `rpsa` binary, byte for byte, and its error exits are the CLI's."""
    from conftest import rpsa_bin

    args = ["train", "--algo", "r1es", "--env", "Hopper-v5", "--steps", "2000", "--seed", "5",
            "--threads", "1", "--set", "eval.every_steps=1000", "--set", "eval.episodes=1",
            "--quiet"]
    for exe, name in ((rpsa_bin(), "bin"), (console_script(), "script")):
        p = subprocess.run([exe, *args, "--out", str(tmp_path / name)], capture_output=True,
                           text=True)
        assert p.returncode == 0, p.stderr
    for f in ("metrics.jsonl", "eval.jsonl", "config.toml"):
        assert (tmp_path / "bin" / f).read_bytes() == (tmp_path / "script" / f).read_bytes(), f
    p = subprocess.run([console_script(), "eval", str(tmp_path / "nowhere")], capture_output=True,
                       text=True, env={**os.environ, "RUST_BACKTRACE": "0"})
    assert p.returncode == 1 and "nowhere" in p.stderr and "panicked" not in p.stderr, p.stderr


def test_the_build_backend_says_a_rust_build_is_running(tmp_path, monkeypatch, capsys):
    """pip hides a backend's output: the lines go to the terminal (here a
    file standing for /dev/tty) and to stderr, around maturin's build."""
    from conftest import REPO

    monkeypatch.syspath_prepend(str(REPO / "crates" / "py" / "build_backend"))
    import maturin
    import rpsa_build

    calls = []
    monkeypatch.setattr(maturin, "build_wheel",
                        lambda *a: calls.append(a) or "rpsa-0-cp310-abi3-linux_x86_64.whl")
    tty = tmp_path / "tty"
    monkeypatch.setattr(rpsa_build, "TTY", str(tty))
    name = rpsa_build.build_wheel(str(tmp_path), {"k": "v"}, None)
    assert name == "rpsa-0-cp310-abi3-linux_x86_64.whl"
    assert calls == [(str(tmp_path), {"k": "v"}, None)]
    said = tty.read_text().splitlines()
    assert said[0] == rpsa_build.START and "compiling the Rust extension" in said[0]
    assert said[1].startswith("rpsa: built rpsa-0-cp310") and said[1].endswith(" s")
    assert capsys.readouterr().err.splitlines() == said
    # The hooks pip calls are all there.
    for hook in ("build_wheel", "build_sdist", "get_requires_for_build_wheel",
                 "prepare_metadata_for_build_wheel", "build_editable"):
        assert callable(getattr(rpsa_build, hook)), hook
