"""The ``rpsa`` command, as ``pip install`` puts it on PATH: the Rust command
line of the extension (``_core.cli_main``), with the MuJoCo library and the
MJCF models of the installed ``mujoco`` and ``gymnasium`` packages."""

from __future__ import annotations

import sys


def main() -> None:
    from . import _core  # importing rpsa first finds libmujoco and the assets

    sys.exit(_core.cli_main(["rpsa", *sys.argv[1:]]))


if __name__ == "__main__":
    main()
