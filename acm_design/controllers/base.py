"""The controller interface: named states, parameters and signals, one named Function.

A controller of the closed loop is a class derived from :class:`Controller`
that declares

* its **states** (e.g. the filter state x_f and the estimate theta_hat of the
  ACM), each with its shape -- their initial values come from
  :meth:`Controller.initial_state`;
* its runtime **parameters** (gains, design parameters) with their shapes --
  their values come from :meth:`Controller.parameter_values`, defaults from
  the experiments file;
* its **diagnostics**, signals recorded at every step besides the common ones;
* its **law**, a pure function on CasADi expressions.

:attr:`Controller.function` assembles one ``ca.Function`` named
``<key>_controller`` whose inputs are :data:`COMMON_INPUTS`, the states and
the parameters, and whose outputs are ``tau``, ``<state>_dot`` for every
state and the diagnostics -- always called by name (dict call).  One
:class:`Layout` per packed vector (states, parameters, signals) owns both its
pack and its unpack.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import casadi as ca
import numpy as np

from acm_design.errors import InputError

#: Inputs every controller Function takes (n = active joints, n_p = model parameters).
COMMON_INPUTS = (
    ("t", "time [s]"),
    ("q", "joint angles [rad]"),
    ("qdot", "joint velocities [rad/s]"),
    ("q_model", "joint angles at which the model terms are evaluated (delayed in 'model' mode)"),
    ("qdot_model", "joint velocities for the model terms"),
    ("q_d", "reference q_d(t) [rad]"),
    ("qdot_d", "reference velocity [rad/s]"),
    ("qddot_d", "reference acceleration [rad/s^2]"),
    ("p_nom", "the designer's nominal model parameters (models/*.toml layout)"),
)


@dataclass(frozen=True)
class Field:
    """One named entry of a packed vector.

    Attributes
    ----------
    name : str
        Identifier (``"theta_hat"``).
    rows, cols : int
        Shape; a vector has ``cols = 1``.
    unit : str
        Unit for CSV headers and documentation (``"rad_s"``, ``"Nm"``; may be empty).
    doc : str
        One line: what it is, with the paper's equation.
    """

    name: str
    rows: int
    cols: int = 1
    unit: str = ""
    doc: str = ""

    @property
    def size(self) -> int:
        """Number of scalars."""
        return self.rows * self.cols

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, cols)."""
        return (self.rows, self.cols)


class Layout:
    """A packed vector of named fields: the one place that packs and unpacks it.

    Matrices are stored column-major (as CasADi does).  :meth:`pack` works on
    numbers, :meth:`unpack` on numbers and on CasADi expressions.

    Parameters
    ----------
    fields : sequence of Field
        In packing order; names must be unique.
    """

    def __init__(self, fields):
        self.fields = tuple(fields)
        names = [f.name for f in self.fields]
        if len(set(names)) != len(names):
            raise ValueError(f"layout fields must be unique: {names}")
        self._offset = {}
        start = 0
        for f in self.fields:
            self._offset[f.name] = start
            start += f.size
        self.size = start

    @property
    def names(self) -> tuple[str, ...]:
        """Field names in packing order."""
        return tuple(f.name for f in self.fields)

    def __getitem__(self, name: str) -> Field:
        for f in self.fields:
            if f.name == name:
                return f
        raise KeyError(name)

    def slice(self, name: str) -> slice:
        """Where ``name`` lives in the packed vector."""
        f = self[name]
        return slice(self._offset[name], self._offset[name] + f.size)

    def pack(self, values: dict) -> np.ndarray:
        """Named values -> packed float vector (every field required, no others)."""
        missing = [n for n in self.names if n not in values]
        extra = sorted(set(values) - set(self.names))
        if missing or extra:
            raise ValueError(f"layout {self.names}: missing {missing}, unknown {extra}")
        out = np.zeros(self.size)
        for f in self.fields:
            arr = np.asarray(values[f.name], dtype=float)
            if f.cols > 1:  # a matrix: only as a matrix (a flat vector's order is ambiguous)
                ok = arr.shape == f.shape
            else:  # a vector: flat, a column, or a scalar for size 1
                ok = arr.size == f.size and (arr.ndim <= 1 or arr.shape == f.shape)
            if not ok:
                raise ValueError(f"{f.name}: expected shape {f.shape}, got {arr.shape}")
            out[self.slice(f.name)] = arr.reshape(f.shape).ravel(order="F")
        return out

    def unpack(self, vector) -> dict:
        """Packed vector (numpy or CasADi) -> named entries (matrices reshaped, column-major)."""
        out = {}
        for f in self.fields:
            part = vector[self.slice(f.name)]
            if isinstance(part, np.ndarray):
                out[f.name] = part.reshape(f.shape, order="F").copy() if f.cols > 1 else part.copy()
            else:
                out[f.name] = ca.reshape(part, f.rows, f.cols) if f.cols > 1 else part
        return out

    def pack_symbolic(self, values: dict):
        """Named CasADi expressions -> one column (the order of :meth:`unpack`)."""
        return ca.vertcat(*[ca.vec(values[n]) for n in self.names])


#: the states a controller whose guarantee is Theorem 2.1 declares (``theorem_2_1``):
#: x_f of the filter (3.11) (with e, e_dot: x of (3.16)) and the estimate theta_hat of (2.7)
FILTER_STATE = "xf"
ESTIMATE_STATE = "theta_hat"


class Controller:
    """Base class of the closed loop's controllers (module doc).

    Parameters
    ----------
    name : str
        The method's name in the experiments file (``"ACM"``).
    arm : tuple
        ``(geometry_key, n_params)`` of the arm (the symbolic model's key).
    entry : dict
        The method's table of the experiments file (its own settings).

    Subclasses set :attr:`key` and :attr:`description` and implement
    :meth:`state_fields`, :meth:`parameter_fields`, :meth:`diagnostic_fields`,
    :meth:`law`, :meth:`parameter_values` and :meth:`initial_state`.
    """

    key = "controller"
    description = ""
    #: fields of the experiments-file entry a controller accepts (besides ``controller``)
    entry_fields: tuple[str, ...] = ()
    #: the design options (``load_design`` overrides) :meth:`parameter_values` and
    #: :meth:`initial_state` read; any other design option does not change its runs
    design_options: tuple[str, ...] = ()
    #: whether Theorem 2.1's bounds (2.17)-(2.18) are this controller's guarantee: its
    #: states hold x_f of (3.11) (with e, e_dot: x of (3.16)) and theta_hat of (2.7), and
    #: P of (2.5) is a parameter (checked by :meth:`__init__`)
    theorem_2_1: bool = False
    #: the states that estimate unknown parameters (the adaptive states; checked by
    #: :meth:`__init__` to be states): theta_hat of (2.7) for the ACM, the regressor's
    #: parameters for Slotine-Li, none for CTM and PID
    estimates: tuple[str, ...] = ()

    def __init__(self, name: str, arm, entry: dict | None = None):
        self.name = name
        self.geometry_key, self.n_params = arm
        self.n = len(self.geometry_key[2])
        self.entry = dict(entry or {})
        unknown = sorted(set(self.entry) - set(self.entry_fields) - {"controller"})
        if unknown:
            known = ", ".join(self.entry_fields) or "none"
            raise InputError(
                f"methods.{name}: unknown field(s) {', '.join(unknown)} for controller "
                f"{self.key!r} (known: {known})"
            )
        self.states = Layout(self.state_fields())
        self.parameters = Layout(self.parameter_fields())
        self.diagnostics = Layout(self.diagnostic_fields())
        if self.theorem_2_1 and not (
            {FILTER_STATE, ESTIMATE_STATE} <= set(self.states.names)
            and "P" in self.parameters.names
        ):
            raise ValueError(
                f"{self.key}: Theorem 2.1 needs the states {FILTER_STATE}, {ESTIMATE_STATE} and P"
            )
        unknown = sorted(set(self.estimates) - set(self.states.names))
        if unknown:
            raise ValueError(f"{self.key}: estimates {unknown} are not states")

    def __eq__(self, other):  # the symbolic graph depends on these only
        return isinstance(other, Controller) and self._identity() == other._identity()

    def __hash__(self):
        return hash(self._identity())

    def _identity(self):
        return (type(self).__qualname__, self.key, self.geometry_key, self.n_params)

    # ------------------------------------------------------------ to implement
    def state_fields(self) -> list[Field]:
        """The controller's states (may be empty)."""
        return []

    def parameter_fields(self) -> list[Field]:
        """The runtime parameters."""
        raise NotImplementedError

    def diagnostic_fields(self) -> list[Field]:
        """Signals recorded at every step besides the common ones."""
        return []

    def law(self, x: dict, dyn: dict) -> dict:
        """The control law on CasADi expressions.

        Parameters
        ----------
        x : dict
            :data:`COMMON_INPUTS`, the states and the parameters by name, and
            ``bodies_nom``: the nominal model's lumped parameters
            (``lumped_parameters(p_nom)`` of the arm's Functions), for the
            ``*_lumped`` dynamics Functions.
        dyn : dict of str to casadi.Function
            The arm's symbolic model (:func:`acm_design.model.dynamics.build_functions`).

        Returns
        -------
        dict
            ``tau``, ``<state>_dot`` for each state and every diagnostic.
        """
        raise NotImplementedError

    def parameter_values(self, design, nominal) -> dict:
        """Numeric parameters for a design (``Design``) and the nominal model."""
        raise NotImplementedError

    def initial_state(self, design, nominal) -> dict:
        """Initial controller states for a design and the nominal model (default: zeros)."""
        return {f.name: np.zeros(f.shape) for f in self.states.fields}

    # ---------------------------------------------------------------- generic
    @property
    def n_estimated(self) -> int:
        """How many parameters the controller estimates: the size of its :attr:`estimates`."""
        return sum(self.states[name].size for name in self.estimates)

    @property
    def output_names(self) -> tuple[str, ...]:
        """``tau``, the state derivatives, the diagnostics."""
        return ("tau", *(f"{s}_dot" for s in self.states.names), *self.diagnostics.names)

    def symbols(self) -> dict:
        """One SX symbol per input (common, states, parameters), by name."""
        n, sym = self.n, ca.SX.sym
        sizes = {"t": (1, 1), "p_nom": (self.n_params, 1)}
        x = {name: sym(name, *sizes.get(name, (n, 1))) for name, _ in COMMON_INPUTS}
        for f in (*self.states.fields, *self.parameters.fields):
            x[f.name] = sym(f.name, f.rows, f.cols)
        return x

    @cached_property
    def function(self) -> ca.Function:
        """``<key>_controller``: named inputs (common, states, parameters) and outputs."""
        return self._assemble(lumped_input=False)

    @cached_property
    def loop_function(self) -> ca.Function:
        """:attr:`function` with the nominal model's lumped parameters as one more input.

        ``<key>_controller_lumped`` takes ``bodies_nom``, the value of the
        arm's ``lumped_parameters`` Function at ``p_nom``
        (:func:`acm_design.model.dynamics.lumped_vector`): the closed loop
        computes it once per chunk instead of at every one of the four RK4
        stages of every step.  The same numbers as :attr:`function` when
        ``bodies_nom`` is the value at ``p_nom`` -- a caller must keep the two
        consistent (Slotine-Li's regressor terms read ``p_nom``, the (3.7)
        model terms ``bodies_nom``); the closed loop derives both from one
        ``p_nom`` (:func:`acm_design.simulation.closed_loop.chunk_function`).
        """
        return self._assemble(lumped_input=True)

    def _assemble(self, lumped_input: bool) -> ca.Function:
        from acm_design.model.dynamics import SX_OPTIONS, build_functions

        x = self.symbols()
        dyn = build_functions(self.geometry_key, self.n_params)
        lumped = dyn["lumped_parameters"]
        if lumped_input:
            bodies = ca.SX.sym("bodies_nom", lumped.sparsity_out("bodies"))
            inputs = {**x, "bodies_nom": bodies}
        else:
            bodies = lumped(params=x["p_nom"])["bodies"]
            inputs = x
        out = self.law({**x, "bodies_nom": bodies}, dyn)
        missing = [k for k in self.output_names if k not in out]
        if missing:
            raise ValueError(f"{self.key}: the law does not return {missing}")
        suffix = "_lumped" if lumped_input else ""
        return ca.Function(
            f"{self.key}_controller{suffix}",
            list(inputs.values()),
            [out[k] for k in self.output_names],
            list(inputs),
            list(self.output_names),
            SX_OPTIONS,  # the same numbers from fewer instructions (gain products shared)
        )
