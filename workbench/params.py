"""Declarative, validated scene parameters.

A scene's configuration is a frozen dataclass whose fields carry a
:func:`param` description (unit, allowed range or choices, docstring).  From
that one definition the CLI (``show``, ``--set``), the service's schemas and
the validation all follow.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import operator
import types
import typing
from dataclasses import dataclass
from typing import Any, get_type_hints

from .errors import InputError, UnknownParameter

_KEY = "workbench_param"


@dataclass(frozen=True)
class ParamSpec:
    """Description of one parameter: unit, bounds, choices and docs."""

    name: str
    kind: type
    default: Any
    unit: str = ""
    doc: str = ""
    min: float | None = None
    max: float | None = None
    min_exclusive: bool = False
    choices: tuple | None = None
    #: for a parameter without a default (``None``): the config attribute (dotted path)
    #: holding the value the run uses in its place, e.g. the case's default
    resolve: str | None = None

    @property
    def optional(self) -> bool:
        """Whether the parameter may be left without a value (its default is None)."""
        return self.default is None

    def allowed(self) -> str:
        """Human-readable description of the allowed values."""
        text = self._allowed()
        return f"{text}, or none (the default)" if self.optional else text

    def _allowed(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(str(c) for c in self.choices)
        if self.kind is bool:
            return "true or false"
        op = ">" if self.min_exclusive else ">="
        lo = "" if self.min is None else f"{op} {self.min}"
        hi = "" if self.max is None else f"<= {self.max}"
        rng = " and ".join(s for s in (lo, hi) if s)
        kind = {int: "an integer", float: "a number", str: "a string"}.get(self.kind, "a value")
        return f"{kind}{' ' + rng if rng else ''}"

    def convert(self, value: Any, strict: bool = False) -> Any:
        """Convert ``value`` (possibly a CLI string) and validate it.

        With ``strict`` (the service's JSON values) no string is parsed: a bool
        must be a bool, an int an int, a float an int or a float, a string a
        string.  An optional parameter takes ``None`` (and, from the CLI,
        ``none``, ``null`` or an empty string): no value, the default.
        """
        v = value
        if self.optional and (v is None or (not strict and isinstance(v, str)
                                            and v.strip().lower() in ("", "none", "null"))):
            return None
        try:
            if self.kind is bool:
                if isinstance(v, str) and not strict:
                    low = v.strip().lower()
                    if low not in ("true", "false", "1", "0", "yes", "no"):
                        raise ValueError
                    v = low in ("true", "1", "yes")
                elif not isinstance(v, bool):
                    raise ValueError
            elif self.kind is int:
                if isinstance(v, bool):
                    raise ValueError
                if isinstance(v, str) and not strict:
                    v = int(v.strip())
                elif isinstance(v, float) and not strict:
                    if not v.is_integer():
                        raise ValueError
                    v = int(v)
                elif not isinstance(v, int):
                    raise ValueError
            elif self.kind is float:
                if isinstance(v, bool) or (strict and not isinstance(v, (int, float))):
                    raise ValueError
                v = float(v.strip()) if isinstance(v, str) else float(v)
                if not math.isfinite(v):
                    raise ValueError
            elif self.kind is str:
                if not isinstance(v, str):
                    raise ValueError
        except (TypeError, ValueError, OverflowError):
            raise InputError(self.name, value, self.allowed()) from None
        if self.choices is not None:
            match = [c for c in self.choices if str(c).lower() == str(v).lower()]
            if not match:
                raise InputError(self.name, value, self.allowed())
            v = match[0]
        if self.min is not None and (v <= self.min if self.min_exclusive else v < self.min):
            raise InputError(self.name, value, self.allowed())
        if self.max is not None and v > self.max:
            raise InputError(self.name, value, self.allowed())
        return v

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable schema entry."""
        return {"name": self.name, "type": self.kind.__name__, "default": self.default,
                "unit": self.unit, "doc": self.doc, "min": self.min, "max": self.max,
                "min_exclusive": self.min_exclusive,
                "choices": list(self.choices) if self.choices is not None else None,
                "allowed": self.allowed(), "resolves_to": None}


def param(default: Any, unit: str = "", doc: str = "", *, min: float | None = None,
          max: float | None = None, min_exclusive: bool = False,
          choices: tuple | None = None, resolve: str | None = None) -> Any:
    """A dataclass field that is a validated scene parameter.

    A ``default`` of None makes the parameter optional: left without a value it
    takes the config attribute ``resolve`` names (e.g. a case's default).
    """
    if (default is None) != (resolve is not None):
        raise ValueError("a parameter has a default, or none and the attribute that resolves it")
    meta = {_KEY: dict(unit=unit, doc=doc, min=min, max=max, min_exclusive=min_exclusive,
                       choices=choices, resolve=resolve)}
    return dataclasses.field(default=default, metadata=meta)


def secant_pairs_param(default: int = 0) -> Any:
    """The scenes' ``newton_secant_pairs`` parameter (``NewtonSettings.secant_pairs``)."""
    return param(default, "", "secant pairs accelerating iterations on a kept Jacobian "
                 "(Anderson); 0: plain chord iterations", min=0, max=50)


#: ``newton_krylov`` where a scene leaves it to the dimension (:func:`krylov_in_use`).
KRYLOV_3D = 20


def krylov_in_use(value: int | None, dim: int) -> int:
    """GMRES products per Krylov correction: ``value``, or :data:`KRYLOV_3D` in 3D and 0 in
    2D where it is None."""
    if value is not None:
        return value
    return KRYLOV_3D if dim == 3 else 0


def krylov_param(default: int | None = 0, doc: str = "GMRES products per Newton correction "
                 "on a kept Jacobian before refreshing it; 0: none", *,
                 resolve: str | None = None) -> Any:
    """The scenes' ``newton_krylov`` parameter (``NewtonSettings.krylov``)."""
    return param(default, "", doc, min=0, max=200, resolve=resolve)


#: The solid's finite-element forms (:class:`~workbench.problem.MonolithicProblem`).
SOLID_FORMS = ("displacement", "hu_washizu")


def solid_form_param(default: str = "displacement") -> Any:
    """The scenes' ``solid_form`` parameter (``MonolithicProblem(solid_form=)``)."""
    return param(default, "", "the solid's finite-element form: displacement, or hu_washizu "
                 "(strain, stress as fields)", choices=SOLID_FORMS)


def time_tolerance_param(default: float = 0.0) -> Any:
    """The scenes' ``time_tolerance`` parameter (``TimeLoop.tolerance``)."""
    return param(default, "", "local error tolerance of a time step, relative "
                 "(docs/time-stepping.md); 0: fixed steps", min=0.0, max=0.1)


def _base_type(hint) -> type:
    """int, float, str or bool of a field's annotation (``float | None`` is float); str
    for anything else."""
    if isinstance(hint, types.UnionType) or typing.get_origin(hint) is typing.Union:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        hint = args[0] if len(args) == 1 else str
    return hint if hint in (int, float, str, bool) else str


# ------------------------------------------------------------------------------------
# The run parameters the scenes share: one definition each, the default (and, where a
# scene words it its own way, the help) given by the scene.

def order_param(default: int | None = 2, doc: str = "order k of velocity and displacement "
                "(pressure k-1) and of the curved geometry (docs/parameters.md)", *,
                min: int = 2, max: int = 5, resolve: str | None = None) -> Any:
    """The scenes' ``order`` parameter (``MonolithicProblem(order=)``)."""
    return param(default, "", doc, min=min, max=max, resolve=resolve)


def time_scheme_param(default: str = "shifted_crank_nicolson",
                      doc: str = "time discretisation") -> Any:
    """The scenes' ``time_scheme`` parameter (:data:`workbench.timestepping.SCHEMES`)."""
    from .timestepping import SCHEMES

    return param(default, "", doc, choices=SCHEMES)


def theta_shift_param(default: float = 1.0, doc: str = "c of the shifted Crank-Nicolson "
                      "scheme, theta = 1/2 + c dt") -> Any:
    """The scenes' ``theta_shift`` parameter (``TimeLoop(shift=)``)."""
    return param(default, "1/s", doc, min=0.0)


def max_halvings_param(default: int, doc: str = "a failed time step is retried in halves, "
                       "down to 1/2^max_halvings of it (docs/parameters.md)") -> Any:
    """The scenes' ``max_halvings`` parameter (``TimeLoop(max_halvings=)``)."""
    return param(default, "", doc, min=0, max=12)


def newton_rtol_param(doc: str = "Newton tolerance: residual reduction per solve") -> Any:
    """The scenes' ``newton_rtol`` parameter (``NewtonSettings.rtol``)."""
    return param(1e-8, "", doc, min=0.0, min_exclusive=True, max=1e-2)


def newton_step_rtol_param(default: float | None, doc: str, resolve: str | None = None) -> Any:
    """The scenes' ``newton_step_rtol`` parameter (``NewtonSettings.step_rtol``)."""
    return param(default, "", doc, min=0.0, min_exclusive=True, max=0.1, resolve=resolve)


def newton_state_rtol_param(default: float = 0.0) -> Any:
    """The scenes' ``newton_state_rtol`` parameter (``NewtonSettings.state_rtol``)."""
    return param(default, "", "end later steps once Newton's error estimate is below this "
                 "times the step's change; 0: off", min=0.0, max=0.1)


def newton_max_iterations_param(default: int = 25) -> Any:
    """The scenes' ``newton_max_iterations`` parameter (``NewtonSettings.max_iterations``)."""
    return param(default, "", "Newton iteration limit per solve", min=1, max=1000)


def newton_step_reference_param(default: str, doc: str) -> Any:
    """The scenes' ``newton_step_reference`` parameter (``NewtonSettings.step_reference``)."""
    from .newton import STEP_REFERENCES

    return param(default, "", doc, choices=STEP_REFERENCES)


def extension_param(default: str = "pseudo_solid", doc: str = "mesh extension operator in "
                    "the fluid (docs/parameters.md)", auto: bool = False) -> Any:
    """The scenes' ``extension`` parameter (:data:`workbench.extension.EXTENSIONS`; with
    ``auto`` also ``"auto"``, the case's)."""
    from .extension import EXTENSIONS

    return param(default, "", doc, choices=(("auto",) if auto else ()) + tuple(EXTENSIONS))


def smagorinsky_param() -> Any:
    """The scenes' ``smagorinsky`` parameter (``FluidModel.smagorinsky``)."""
    return param(0.1, "", "Smagorinsky constant C_s of an eddy viscosity (C_s h)^2 |S|; 0: none "
                 "(docs/parameters.md)", min=0.0, max=1.0)


def eddy_viscosity_param() -> Any:
    """The scenes' ``eddy_viscosity`` parameter (``FluidModel.eddy_viscosity``)."""
    from .fluid import FluidModel

    return param("explicit", "", "eddy viscosity's |S|: explicit (extrapolated state) or "
                 "implicit (new level) (docs/parameters.md)",
                 choices=FluidModel.EDDY_VISCOSITIES)


def convection_velocity_param() -> Any:
    """The scenes' ``convection_velocity`` parameter (``FluidModel.convection_velocity``)."""
    from .fluid import FluidModel

    return param("implicit", "", "momentum convected by: implicit (the unknown) or extrapolated "
                 "(an Oseen step) (docs/parameters.md)",
                 choices=FluidModel.CONVECTION_VELOCITIES)


def vtk_param() -> Any:
    """The scenes' ``vtk`` parameter (``Recorder(vtk=)``)."""
    return param(False, "", "write fields to VTK (.vtu + .pvd) in the output directory")


def vtk_every_param(default: int = 10) -> Any:
    """The scenes' ``vtk_every`` parameter (``Recorder(vtk_every=)``)."""
    return param(default, "", "write VTK every n-th time step", min=1)


def specs(config_cls: type) -> list[ParamSpec]:
    """The :class:`ParamSpec` of every parameter of a config dataclass."""
    hints = get_type_hints(config_cls)
    out = []
    for f in dataclasses.fields(config_cls):
        meta = f.metadata.get(_KEY)
        if meta is None:
            continue
        kind = _base_type(hints[f.name])
        out.append(ParamSpec(name=f.name, kind=kind, default=f.default, **meta))
    return out


def make_config(config_cls: type, values: dict[str, Any] | None = None, base: Any = None,
                strict: bool = False):
    """Build a validated config from ``values`` (names to raw values).

    Unknown names raise :class:`InputError` naming the parameter and listing
    the known ones.  ``base`` (a config instance) supplies values not given.
    ``strict`` parses no strings (see :meth:`ParamSpec.convert`).
    """
    values = dict(values or {})
    by_name = {s.name: s for s in specs(config_cls)}
    for name in values:
        if name not in by_name:
            raise UnknownParameter(name, values[name], sorted(by_name))
    kwargs = {}
    for name, spec in by_name.items():
        if name in values:
            kwargs[name] = spec.convert(values[name], strict)
        elif base is not None:
            kwargs[name] = getattr(base, name)
    cfg = config_cls(**kwargs)
    check = getattr(cfg, "check", None)
    if check is not None:
        check()
    return cfg


def as_dict(config: Any) -> dict[str, Any]:
    """Parameter values of a config instance, by name."""
    return {s.name: getattr(config, s.name) for s in specs(type(config))}


def resolved(config: Any) -> dict[str, Any]:
    """The values a config's optional parameters resolve to (their ``resolve``
    attributes), by name."""
    return {s.name: operator.attrgetter(s.resolve)(config) for s in specs(type(config))
            if s.resolve is not None}


def validated_on_construction(config_cls: type) -> type:
    """Make ``config_cls(...)`` validate itself as :func:`make_config` does: each
    parameter converted and checked (an :class:`InputError`, a ValueError naming the
    parameter, the value and what is allowed), then the config's own ``check()``.

    Applied to every scene's config by :class:`workbench.scene.Scene`, so a config
    built directly in Python is checked like one from the command line.  Python values
    are taken as they are (strings are not parsed; NumPy scalars count as numbers).
    """
    if config_cls.__dict__.get("_workbench_validated", False):
        return config_cls
    init = config_cls.__init__

    @functools.wraps(init)
    def __init__(self, *args, **kwargs):
        init(self, *args, **kwargs)
        for spec in specs(type(self)):
            value = getattr(self, spec.name)
            given = value.item() if hasattr(value, "item") and not isinstance(
                value, (str, bytes)) else value
            checked = spec.convert(given, strict=True)
            if checked is not value:
                object.__setattr__(self, spec.name, checked)
        check = getattr(self, "check", None)
        if check is not None:
            check()

    config_cls.__init__ = __init__
    config_cls._workbench_validated = True
    return config_cls
