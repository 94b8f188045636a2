"""Locating MuJoCo and the Franka Panda model that ships inside gymnasium-robotics.

Only the asset files (MJCF fragments and meshes, Apache-2.0, from
``gymnasium_robotics/envs/assets/kitchen_franka/franka_assets``) are used; gymnasium's
environments are never imported. Both packages are the ``[sim]`` extra.
"""

from __future__ import annotations

import functools
import importlib.util
import os
import re
from pathlib import Path
from types import ModuleType

from demoskill.exceptions import SimulationError

#: Offscreen rendering without a display; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

_INSTALL_HINT = "install the simulator extra: pip install 'demoskill[sim]'"
#: Where the Panda assets sit inside the gymnasium_robotics package.
PANDA_ASSET_SUBDIR = Path("envs", "assets", "kitchen_franka", "franka_assets")


def require_mujoco() -> ModuleType:
    """Import and return :mod:`mujoco`, or raise :class:`SimulationError` saying what to do."""
    try:
        import mujoco
    except ImportError as exc:
        raise SimulationError(f"MuJoCo is not installed ({exc}); {_INSTALL_HINT}") from None
    return mujoco


@functools.cache
def panda_asset_dir() -> Path:
    """The folder holding the Panda's MJCF fragments and ``meshes/``."""
    spec = importlib.util.find_spec("gymnasium_robotics")
    if spec is None or not spec.submodule_search_locations:
        raise SimulationError(
            f"gymnasium-robotics (the Panda model) is not installed; {_INSTALL_HINT}"
        )
    folder = Path(next(iter(spec.submodule_search_locations))) / PANDA_ASSET_SUBDIR
    for name in ("assets.xml", "chain.xml", "actuator.xml"):
        if not (folder / name).is_file():
            raise SimulationError(
                f"the Panda model file {name} is missing from gymnasium-robotics at {folder}; "
                "expected gymnasium-robotics==1.4.2"
            )
    return folder


def panda_fragment(name: str) -> str:
    """An MJCF fragment (``assets.xml``, ``chain.xml``, ``actuator.xml``) without its wrapper.

    The fragments are ``<mujocoinclude>`` files; their bodies are returned for inlining into a
    scene so that no file needs to be written next to the installed package.
    """
    text = (panda_asset_dir() / name).read_text()
    text = re.sub(r"<!--.*?-->", "", text, flags=re.DOTALL)
    return re.sub(r"</?mujocoinclude>", "", text)


@functools.cache
def panda_mesh_assets() -> dict[str, bytes]:
    """Mesh files keyed as the fragments name them (``franka_assets/meshes/...``)."""
    folder = panda_asset_dir()
    return {
        f"franka_assets/{path.relative_to(folder).as_posix()}": path.read_bytes()
        for path in sorted((folder / "meshes").rglob("*.stl"))
    }
