r"""The roll problem's decision variables, laid out as each solver needs them.

Both layouts hold the same unknowns and give the same expressions of them, so
:func:`hashi_plan.primitives.roll.problem.build_roll` writes its rows once:

- **compact** (IPOPT): per knot k the stick states :math:`x_k` (6), the item's centre
  :math:`p_k`, each contact's surface coordinates :math:`s_{i,k}`, force :math:`f_{i,k}` and
  torsion :math:`t_{i,k}`. Rates and accelerations are differences of neighbouring knots:
  :math:`\dot x_k = (x_{k+1} - x_k)/\Delta t`,
  :math:`\ddot p_k = (p_{k+1} - 2 p_k + p_{k-1})/\Delta t^2`.
- **staged** (FATROP): per knot a state :math:`X_k = (x, p, w, s_0, s_1, f_0, f_1, t_0, t_1)`
  with :math:`w_k = (p_k - p_{k-1})/\Delta t` the centre's velocity over the interval before,
  and per interval a control :math:`U_k`, the rates of all of them but ``w``:
  :math:`X_{k+1} = X_k + \Delta t\,U_k` and :math:`w_{k+1} = \dot p_k`. The same rate is then
  :math:`U_k`'s and the same central acceleration :math:`(\dot p_k - w_k)/\Delta t`, and the
  next knot's quantities, which the rolling rows of interval k need, are written as
  :math:`X_k + \Delta t\,U_k`: every row of stage k involves :math:`X_k` and :math:`U_k`
  alone, the block structure FATROP's detection reads. It also reads the rows in order, so
  they must be declared stage by stage, each stage's gap row first (:meth:`begin_stage`).

Before the first knot and after the last the item is at rest (:math:`p_{-1} = p_0`,
:math:`p_K = p_{K-1}`), as the central differences assume.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hashi_plan.primitives.core.setup import locate

LAYOUTS = {"ipopt": "compact", "fatrop": "staged"}


@dataclass(frozen=True)
class KnotView:
    """One knot's unknowns (CasADi expressions): stick states (6), item centre (3), and per
    contact the surface coordinates, force (3) and torsion over the torsional friction
    length (scalar)."""

    x: ca.MX
    centre: ca.MX
    coords: tuple
    force: tuple
    torsion: tuple


class RollVariables:
    """The roll's unknowns in one of the two layouts (see the module docstring).

    Args:
        opti: the problem the variables are made in.
        n_knots: knot count K.
        surface_size: number of surface coordinates per contact.
        dt: knot spacing [s].
        staged: the staged (FATROP) layout, else the compact one.
    """

    def __init__(self, opti: ca.Opti, n_knots: int, surface_size: int, dt: float, staged: bool):
        self.opti, self.n_knots, self.dt, self.staged = opti, n_knots, dt, staged
        z = surface_size
        # offsets in the staged state: x, p, w, s0, s1, f0, f1, t0, t1
        self._slices = {
            "x": slice(0, 6),
            "p": slice(6, 9),
            "w": slice(9, 12),
            "s": (slice(12, 12 + z), slice(12 + z, 12 + 2 * z)),
            "f": (slice(12 + 2 * z, 15 + 2 * z), slice(15 + 2 * z, 18 + 2 * z)),
            "t": (18 + 2 * z, 19 + 2 * z),
        }
        self.nx = 20 + 2 * z
        # the state's entries that a control moves (all but w)
        self._moving = [i for i in range(self.nx) if not 9 <= i < 12]
        self._steps: dict[int, ca.MX] = {}
        self._next: dict[int, KnotView] = {}
        if staged:
            # states and controls alternate, in stage order: X_0, U_0, X_1, ..., X_{K-1}
            self.states, self.controls = [], []
            for k in range(n_knots):
                self.states.append(opti.variable(self.nx))
                if k < n_knots - 1:
                    self.controls.append(opti.variable(self.nx - 3))
            self._knots = [self._view(state) for state in self.states]
        else:
            xs = [opti.variable(6) for _ in range(n_knots)]
            ps = [opti.variable(3) for _ in range(n_knots)]
            ss = [[opti.variable(z) for _ in (0, 1)] for _ in range(n_knots)]
            fs = [[opti.variable(3) for _ in (0, 1)] for _ in range(n_knots)]
            ts = [[opti.variable() for _ in (0, 1)] for _ in range(n_knots)]
            self._knots = [
                KnotView(xs[k], ps[k], tuple(ss[k]), tuple(fs[k]), tuple(ts[k]))
                for k in range(n_knots)
            ]
        self.where: dict[str, np.ndarray] = {}  # filled by locate()
        self.nx_total = 0  # the unknowns in opti.x, by locate()

    def knot(self, k: int) -> KnotView:
        """Knot ``k``'s unknowns."""
        return self._knots[k]

    def next_knot(self, k: int) -> KnotView:
        """Knot ``k + 1``'s unknowns as stage ``k`` writes them (staged: :math:`X_k + \\Delta t
        U_k`, not the next state's own variable)."""
        if not self.staged:
            return self._knots[k + 1]
        if k not in self._next:
            self._next[k] = self._view(self._step(k))
        return self._next[k]

    def stick_rates(self, k: int):
        """The stick states' rates on the interval after knot ``k`` (zero at the last)."""
        if k == self.n_knots - 1:
            return ca.DM.zeros(6)
        if self.staged:
            return self.controls[k][0:6]
        return (self._knots[k + 1].x - self._knots[k].x) / self.dt

    def acceleration(self, k: int):
        """The centre's central-difference acceleration at knot ``k`` [m/s^2] (at rest
        before the first knot and after the last)."""
        if self.staged:
            after = self.controls[k][6:9] if k < self.n_knots - 1 else ca.DM.zeros(3)
            return (after - self.states[k][self._slices["w"]]) / self.dt
        prev, nxt = max(k - 1, 0), min(k + 1, self.n_knots - 1)
        p = [self._knots[j].centre for j in (prev, k, nxt)]
        return (p[2] - 2 * p[1] + p[0]) / self.dt**2

    def begin_stage(self, k: int) -> None:
        """Declare stage ``k``'s gap row (staged only; call before any other row of stage
        ``k``)."""
        if self.staged and k < self.n_knots - 1:
            self.opti.subject_to(self.states[k + 1] == self._step(k))

    def start_displacement(self):
        """The centre's displacement over the first interval and, staged, over the one
        before (``w_0``, which no other row involves): zero, as the roll starts at rest."""
        if self.staged:
            before = self.states[0][self._slices["w"]]
            return self.dt * ca.vertcat(self.controls[0][6:9], before)
        return self._knots[1].centre - self._knots[0].centre

    def end_displacement(self):
        """The centre's displacement over the last interval, backward (from the last knot to
        the one before), as the stage before the last writes it: zero, as the roll ends at
        rest."""
        if self.staged:
            return -self.dt * self.controls[-1][6:9]
        return self._knots[-2].centre - self._knots[-1].centre

    def initial(self, guess: dict) -> np.ndarray:
        """The initial guess as one vector in ``opti.x``'s order, from each knot's ``x``
        (K, 6) and ``centre`` (K, 3) and each contact's ``coords`` (2, K, size), ``force``
        (2, K, 3) and ``torsion`` (2, K); the staged layout's controls and ``w`` are the
        rates between the knots, so that the gap rows hold at the start."""
        x0 = np.zeros(self.nx_total)
        for name in ("x", "centre", "coords", "force", "torsion"):
            x0[self.where[name]] = guess[name]
        if self.staged:
            states = x0[self.where["states"]]  # w still zero
            rates = np.diff(states, axis=0) / self.dt
            x0[self.where["controls"]] = rates[:, self._moving]
            x0[self.where["states"][1:, 9:12]] = rates[:, 6:9]
        return x0

    def locate(self) -> None:
        """Find where each unknown lies in ``opti.x``, once the problem is complete (``Opti``
        counts a variable in ``x`` once a row or the objective involves it), as
        :attr:`where`: ``x`` (K, 6), ``centre`` (K, 3), ``coords`` (2, K, size), ``force``
        (2, K, 3), ``torsion`` (2, K), and staged also ``states`` (K, nx) and ``controls``
        (K - 1, nx - 3)."""
        knots = self._knots
        parts = {
            "x": [ca.horzcat(*(kn.x for kn in knots))],
            "centre": [ca.horzcat(*(kn.centre for kn in knots))],
            "coords": [ca.horzcat(*(kn.coords[i] for kn in knots)) for i in (0, 1)],
            "force": [ca.horzcat(*(kn.force[i] for kn in knots)) for i in (0, 1)],
            "torsion": [ca.horzcat(*(kn.torsion[i] for kn in knots)) for i in (0, 1)],
        }
        if self.staged:
            parts["states"] = [ca.horzcat(*self.states)]
            parts["controls"] = [ca.horzcat(*self.controls)]
        self.nx_total = self.opti.nx  # Opti bakes the problem to count: 30 ms, so once
        names = list(parts)
        flat = (block for name in names for block in parts[name])
        values = iter(locate(self.opti, *flat, nx=self.nx_total))
        found = {}
        for name in names:
            blocks = [next(values).T for _ in parts[name]]
            found[name] = blocks[0] if len(blocks) == 1 else np.stack(blocks)
        found["torsion"] = found["torsion"].reshape(2, self.n_knots)
        self.where = found

    def _step(self, k: int):
        """:math:`X_{k+1}` as a function of :math:`X_k` and :math:`U_k`, built once per stage
        (the gap row and the next knot's views share it)."""
        if k not in self._steps:
            state, control = self.states[k], self.controls[k]
            moved = state[self._moving] + self.dt * control
            self._steps[k] = ca.vertcat(moved[0:9], control[6:9], moved[9:])
        return self._steps[k]

    def _view(self, state) -> KnotView:
        sl = self._slices
        return KnotView(
            state[sl["x"]],
            state[sl["p"]],
            tuple(state[s] for s in sl["s"]),
            tuple(state[s] for s in sl["f"]),
            tuple(state[s] for s in sl["t"]),
        )
