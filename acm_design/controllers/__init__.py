"""Stage 3, controllers: one module per method, behind one interface.

``base`` (:class:`~acm_design.controllers.base.Controller`, ``Field``,
``Layout``), ``compensator_law`` (the linear compensator (3.9), (3.11)),
``acm`` (the paper's method), ``ctm`` (computed torque), ``pid`` (the ACM
without its adaptive robust term), ``slotine_li`` (Slotine-Li adaptive
control).

The experiments file names each method and its controller module
(``[methods.SL] controller = "slotine_li"``); :func:`make_controller` finds
the module's :class:`Controller` subclass by that name, so a new controller is
one new module here plus its entry in the file.
"""

from __future__ import annotations

import importlib
import pkgutil
from pathlib import Path

from acm_design.controllers.base import Controller, Field, Layout
from acm_design.errors import InputError

__all__ = ["Controller", "Field", "Layout", "available_controllers", "make_controller"]

_NOT_CONTROLLERS = {"base", "compensator_law", "discrete"}


def available_controllers() -> list[str]:
    """Names of the controller modules in this package."""
    folder = Path(__file__).parent
    return sorted(
        m.name
        for m in pkgutil.iter_modules([str(folder)])
        if m.name not in _NOT_CONTROLLERS and not m.name.startswith("_")
    )


def controller_class(key: str) -> type[Controller]:
    """The :class:`Controller` subclass of module ``acm_design.controllers.<key>``."""
    known = available_controllers()
    if key not in known:
        raise InputError(f"controller {key!r} unknown (known: {', '.join(known)})")
    module = importlib.import_module(f"acm_design.controllers.{key}")
    classes = [
        c
        for c in vars(module).values()
        if isinstance(c, type) and issubclass(c, Controller) and c.key == key
    ]
    if len(classes) != 1:
        raise InputError(f"controller module {key!r} must define one Controller with key {key!r}")
    return classes[0]


def make_controller(name: str, entry: dict, arm) -> Controller:
    """The controller of method ``name`` from its experiments-file ``entry``.

    Parameters
    ----------
    name : str
        Method name (``"SL"``).
    entry : dict
        ``[methods.NAME]`` of the experiments file; ``controller`` names the module.
    arm : tuple
        ``(geometry_key, n_params)`` of the arm.
    """
    key = entry.get("controller")
    if not isinstance(key, str):
        raise InputError(f"methods.{name}.controller = {key!r}: expected a module name (text)")
    return controller_class(key)(name, arm, entry)
