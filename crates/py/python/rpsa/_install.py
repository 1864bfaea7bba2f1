"""Finds the MuJoCo library and the MJCF models that rpsa uses, in the installed
``mujoco==3.17.0`` and ``gymnasium==1.4.0`` packages, before the extension loads.

The wheel ships neither: the extension needs ``libmujoco.so.3.17.0`` (found through
an rpath ``$ORIGIN/../mujoco`` and, here, loaded by path first) and reads the
Gymnasium 1.4.0 assets from ``$RPSA_ASSETS_DIR``, which is set to the installed
gymnasium's ``envs/mujoco/assets`` unless it is set already. A missing or
mismatched package is an ImportError that says what to install.
"""

from __future__ import annotations

import ctypes
import importlib.metadata
import importlib.util
import os

MUJOCO_VERSION = "3.17.0"
GYMNASIUM_VERSION = "1.4.0"


def _package_dir(name: str) -> str | None:
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        return None
    return list(spec.submodule_search_locations)[0]


def _version(name: str) -> str | None:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def _fix(pkg: str, version: str) -> str:
    return f"pip install {pkg}=={version}"


def prepare() -> None:
    """Checks mujoco and gymnasium, loads libmujoco, points rpsa at the assets."""
    mj_version = _version("mujoco")
    mj_dir = _package_dir("mujoco")
    if mj_version is None or mj_dir is None:
        raise ImportError(
            f"rpsa needs the mujoco package, version {MUJOCO_VERSION}, which is not installed: "
            f"{_fix('mujoco', MUJOCO_VERSION)}"
        )
    if mj_version != MUJOCO_VERSION:
        raise ImportError(
            f"rpsa needs mujoco=={MUJOCO_VERSION} (its libmujoco.so.{MUJOCO_VERSION}), "
            f"but mujoco {mj_version} is installed: {_fix('mujoco', MUJOCO_VERSION)}"
        )
    lib = os.path.join(mj_dir, f"libmujoco.so.{MUJOCO_VERSION}")
    if not os.path.isfile(lib):
        raise ImportError(
            f"the mujoco {mj_version} package has no {os.path.basename(lib)} in {mj_dir}: "
            f"reinstall it with `pip install --force-reinstall mujoco=={MUJOCO_VERSION}`"
        )
    # Loaded by path, globally: the extension's NEEDED libmujoco.so.3.17.0 is then
    # this one, wherever the rpath points.
    ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)

    if "RPSA_ASSETS_DIR" not in os.environ:
        gym_version = _version("gymnasium")
        gym_dir = _package_dir("gymnasium")
        if gym_version is None or gym_dir is None:
            raise ImportError(
                f"rpsa needs gymnasium=={GYMNASIUM_VERSION} (its MuJoCo models), which is not "
                f"installed: {_fix('gymnasium', GYMNASIUM_VERSION)}"
            )
        if gym_version != GYMNASIUM_VERSION:
            raise ImportError(
                f"rpsa needs gymnasium=={GYMNASIUM_VERSION} (its MuJoCo models), but gymnasium "
                f"{gym_version} is installed: {_fix('gymnasium', GYMNASIUM_VERSION)} "
                f"(or set RPSA_ASSETS_DIR to a folder of Gymnasium {GYMNASIUM_VERSION}'s assets)"
            )
        os.environ["RPSA_ASSETS_DIR"] = os.path.join(gym_dir, "envs", "mujoco", "assets")


def check(core) -> None:
    """After the extension loaded: the library's version and every asset's hash."""
    found = core.mujoco_version()
    if found != MUJOCO_VERSION:
        raise ImportError(
            f"rpsa loaded MuJoCo {found}, but needs {MUJOCO_VERSION}: "
            f"{_fix('mujoco', MUJOCO_VERSION)}"
        )
    try:
        core.check_install()
    except ImportError as e:
        raise ImportError(
            f"{e}\n(rpsa reads the MuJoCo models of the installed gymnasium package: "
            f"`pip install --force-reinstall gymnasium=={GYMNASIUM_VERSION}`, or set RPSA_ASSETS_DIR)"
        ) from None
