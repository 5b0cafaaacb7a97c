"""The workbench's scenes.  ``SCENES`` maps each scene name to its :class:`workbench.scene.Scene`.

Adding a scene: write ``models/<name>.py`` exposing ``SCENE`` and add its
module name to ``_MODULES``.  The core finds the scenes through :func:`scenes`, the
``fsi_workbench.scenes`` entry point (:func:`workbench.scene.scenes`).
"""

from __future__ import annotations

import importlib

from workbench.scene import Scene

_MODULES = ("turek_hron", "robotic_fish", "pneunet", "soft_eel")


def _load() -> dict[str, Scene]:
    out = {}
    for mod in _MODULES:
        scene = importlib.import_module(f"models.{mod}").SCENE
        out[scene.name] = scene
    return out


_SCENES: dict[str, Scene] | None = None


def __getattr__(name: str):
    # ``models.SCENES`` is built on first use, so importing one scene module
    # does not import them all
    global _SCENES
    if name == "SCENES":
        if _SCENES is None:
            _SCENES = _load()
        return _SCENES
    raise AttributeError(f"module 'models' has no attribute {name!r}")


def scenes() -> dict[str, Scene]:
    """``SCENES``: the scene provider of the ``fsi_workbench.scenes`` entry point."""
    return __getattr__("SCENES")


def get_scene(name: str) -> Scene:
    """The scene called ``name``; InputError listing the known ones otherwise."""
    from workbench.scene import lookup

    return lookup(__getattr__("SCENES"), name)
