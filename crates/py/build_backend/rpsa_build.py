"""The package's PEP 517 build backend: maturin's, saying on the terminal that
a Rust build is running.

pip hides a build backend's output unless it runs with ``-v``, so a first
``pip install .`` would compile the Rust extension for minutes behind a bare
spinner. ``build_wheel`` and ``build_editable`` write one line before cargo
starts and one when it is done, to the controlling terminal when there is
one (pip captures stdout and stderr, not the terminal) and to stderr (what
``pip install -v`` and CI logs show). Everything else is maturin's.
"""

from __future__ import annotations

import sys
import time
from typing import Any

import maturin
from maturin import (  # noqa: F401  (the PEP 517 hooks, re-exported)
    build_sdist,
    get_requires_for_build_editable,
    get_requires_for_build_sdist,
    get_requires_for_build_wheel,
    prepare_metadata_for_build_editable,
    prepare_metadata_for_build_wheel,
)

#: Where the lines go besides stderr; None when there is no terminal.
TTY = "/dev/tty"

START = (
    "rpsa: compiling the Rust extension with cargo (a first build takes a few minutes; "
    "`pip install -v .` shows cargo's progress)"
)


def _say(msg: str) -> None:
    print(msg, file=sys.stderr, flush=True)
    if TTY is None:
        return
    try:
        with open(TTY, "a") as tty:
            tty.write(msg + "\n")
    except OSError:
        pass  # no controlling terminal (CI, a daemon): stderr has it


def _timed(build: Any, *args: Any, **kwargs: Any) -> str:
    _say(START)
    t0 = time.monotonic()
    name = build(*args, **kwargs)
    _say(f"rpsa: built {name} in {time.monotonic() - t0:.0f} s")
    return name


def build_wheel(wheel_directory, config_settings=None, metadata_directory=None):
    return _timed(maturin.build_wheel, wheel_directory, config_settings, metadata_directory)


def build_editable(wheel_directory, config_settings=None, metadata_directory=None):
    return _timed(maturin.build_editable, wheel_directory, config_settings, metadata_directory)
