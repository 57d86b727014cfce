"""Can friction hold the item still? The grasp's last knot, at rest, asks its two contact
forces to balance the item's weight with no moment, inside the friction cones and the
torsion bound: a necessary condition of every grasp, which the closed-form cone check
(:func:`~hashi_plan.primitives.grasp.budget.check_line_in_cones`) decides only where both
normals are horizontal. Elsewhere (an item grasped above its equator, as the flat edamame
is) it is a small linear program: :func:`holds_still` for one grasp, and
:func:`holds_still_many` for many, which solves each row's program in closed form where the
grasp has the symmetry every shipped shape gives it.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog

from hashi_plan.primitives.core.scene import GRAVITY, Scene

#: Sides of the polygon drawn around each smooth friction cone by :func:`holds_still`:
#: outside the cone, so that a refusal by it is one the cone makes too.
CONE_SIDES = 16


def holds_still(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    load: np.ndarray,
    mu: float,
    mu_t: float,
) -> bool:
    """Whether two contacts can hold the item still against ``load``: forces ``f_i`` in
    their friction cones and torsions ``|tau_i| <= mu_t f_i . n_i`` with
    ``f_0 + f_1 = load`` and ``sum (p_i - c) x f_i + tau_i n_i = 0``.

    The grasp's lifted knots ask this of its forces (the last knot, at rest, asks exactly
    this with ``load = -m g_eff``), so a grasp it refuses cannot be planned. Each smooth cone
    ``|f_t| <= mu f_n`` is replaced by the polygon of :data:`CONE_SIDES` sides around it,
    which holds it: a linear program (SciPy's HiGHS), about 2 ms. Where both normals are
    horizontal, the feasibility query asks
    :func:`~hashi_plan.primitives.grasp.budget.check_line_in_cones` instead, in closed form.

    Args:
        points, normals: the contacts (gripper frame) [m], and their unit normals into the
            item, ``(2, 3)``.
        com: the centre of mass [m].
        load: the force the two contacts carry together [N].
        mu, mu_t: friction and torsional friction [1, m], with the margin.
    """
    equal = np.zeros((6, 8))
    equal[:3, :3] = equal[:3, 3:6] = np.eye(3)
    for i in (0, 1):
        equal[3:, 3 * i : 3 * i + 3] = _cross_matrix(points[i] - com)
        equal[3:, 6 + i] = normals[i]
    rows = []
    for i, cone in enumerate(_cone_rows(normals, mu)):
        for side in cone:
            row = np.zeros(8)
            row[3 * i : 3 * i + 3] = side
            rows.append(row)
        for sign in (1.0, -1.0):
            row = np.zeros(8)
            row[6 + i] = sign
            row[3 * i : 3 * i + 3] = -mu_t * normals[i]
            rows.append(row)
    result = linprog(
        np.zeros(8),
        A_ub=np.array(rows),
        b_ub=np.zeros(len(rows)),
        A_eq=equal,
        b_eq=np.concatenate([load, np.zeros(3)]),
        bounds=[(None, None)] * 8,
        method="highs",
    )
    return result.status != 2  # 2: infeasible; 0 found forces (nothing else can happen here)


def least_normal_forces(
    normals: np.ndarray, load: np.ndarray, mu: float, min_squeeze: float
) -> tuple[float, float, float]:
    """The least normal forces two contacts need to carry ``load`` together with friction:
    ``f_0 + f_1 = load`` with each ``f_i`` in the polygon of :data:`CONE_SIDES` sides around
    its cone ``|f_t| <= mu f_n`` and ``f_i . n_i >= min_squeeze``.

    Returns the least larger normal force, and each contact's least normal force on its own
    [N]: three linear programs (SciPy's HiGHS), ``nan`` where no forces carry the load. The
    moment is not asked (the item may be turning), and the polygon lies outside the cone, so
    each is a lower bound of what the grasp needs: a necessary condition. Where the normals
    are opposite, :func:`~hashi_plan.primitives.grasp.budget.squeeze_budget` has the same
    bounds in closed form.

    Args:
        normals: the contacts' unit normals into the item ``(2, 3)``.
        load: the force the contacts carry together [N], ``(3,)``.
        mu: friction, with the margin [1].
        min_squeeze: the least normal force at each contact [N].
    """
    # x = (f_0, f_1, N): the cones' sides, each normal at least min_squeeze and at most N
    rows, bounds = [], []
    for i, cone in enumerate(_cone_rows(normals, mu)):
        for side in cone:
            row = np.zeros(7)
            row[3 * i : 3 * i + 3] = side
            rows.append(row)
            bounds.append(0.0)
        for sign, bound in ((-1.0, -min_squeeze), (1.0, 0.0)):
            row = np.zeros(7)
            row[3 * i : 3 * i + 3] = sign * normals[i]
            row[6] = -1.0 if sign > 0 else 0.0
            rows.append(row)
            bounds.append(bound)
    equal = np.zeros((3, 7))
    equal[:, :3] = equal[:, 3:6] = np.eye(3)
    least = []
    objectives = np.zeros((3, 7))  # the larger normal force, then each one's
    objectives[0, 6], objectives[1, :3], objectives[2, 3:6] = 1.0, normals[0], normals[1]
    for objective in objectives:
        result = linprog(
            objective, A_ub=np.array(rows), b_ub=np.array(bounds), A_eq=equal, b_eq=load,
            bounds=[(None, None)] * 7, method="highs",
        )  # fmt: skip
        least.append(float(result.fun) if result.status == 0 else np.nan)
    return least[0], least[1], least[2]


def least_symmetric_normals(
    normals: np.ndarray, load: np.ndarray, mu: float, min_squeeze: float
) -> np.ndarray:
    """:func:`least_normal_forces`' least larger normal force for many grasps at once,
    stick 0's normals ``(N, 3)`` with stick 1's their half turn about the vertical, and one
    vertical ``load`` [N]; ``inf`` where no forces carry it.

    The programme's feasible set is then half-turn symmetric and convex, so it holds a
    symmetric optimum: ``f_1 = H f_0``, both normals ``a``, and ``f_0`` carries half the
    load, ``w = L_z / 2`` (the horizontal parts cancel). With ``c`` the normal's vertical
    part and ``u`` the vertical's direction in its tangent plane, the tangential force's
    vertical part spans ``+-a sqrt(1 - c^2) h``, ``h`` the cone polygon's reach along ``u``
    (:func:`_cone_rows`' polygon, per unit normal force). So ``a = max(min_squeeze, w / (c +
    sqrt(1 - c^2) h))``, where also ``a (c - sqrt(1 - c^2) h) <= w`` (else the least squeeze
    itself pushes the item away). Hand-written for the same reason as
    :func:`holds_still_many`.

    Raises:
        ValueError: a load that is not vertical.
    """
    if abs(load[0]) + abs(load[1]) > 1e-12 * abs(load[2]):
        raise ValueError("least_symmetric_normals needs a vertical load")
    up = np.array([0.0, 0.0, np.sign(load[2]) or 1.0])
    w = 0.5 * abs(load[2])
    c = normals @ up
    along = up - c[:, None] * normals  # the vertical in each tangent plane, |along| = sin
    sine = np.linalg.norm(along, axis=1)
    u = along / np.where(sine > 0.0, sine, 1.0)[:, None]
    # the polygon: every side t . (cos k t1 + sin k t2) <= spread (n . f); its corners
    spread = mu / np.cos(np.pi / CONE_SIDES)
    t1, t2 = _tangents(normals)
    corners = np.linspace(0.0, 2.0 * np.pi, CONE_SIDES, endpoint=False) + np.pi / CONE_SIDES
    radius = spread / np.cos(np.pi / CONE_SIDES)
    reach = radius * np.max(
        np.cos(corners)[None, :] * np.sum(t1 * u, axis=1)[:, None]
        + np.sin(corners)[None, :] * np.sum(t2 * u, axis=1)[:, None],
        axis=1,
    )
    lift, push = c + sine * reach, c - sine * reach
    with np.errstate(divide="ignore"):
        least = np.where(lift > 0.0, w / lift, np.inf)
    least = np.maximum(least, min_squeeze)
    return np.where(least * push <= w * (1.0 + 1e-12), least, np.inf)


def resting_load(scene: Scene) -> np.ndarray:
    """The force the sticks carry at the grasp's last knot, at rest in the gripper: the
    item's weight, ``-m R^T g`` (gripper frame) [N]."""
    return -scene.item.mass * scene.knot_bases[-1].rotation.T @ GRAVITY


def _cross_matrix(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


#: How far a row's bounds may cross before :func:`holds_still_many` refuses it, relative to
#: the load [1]: round-off, not friction, decides closer than that.
TOLERANCE = 1e-9


def holds_still_many(
    points: np.ndarray,
    normals: np.ndarray,
    com: np.ndarray,
    load: np.ndarray,
    mu: float,
    mu_t: float,
) -> np.ndarray:
    """:func:`holds_still` of many grasps at once, ``points`` and ``normals`` ``(2, N, 3)``,
    one ``com`` and one vertical ``load`` (along z); ``(N,)`` bool.

    The shapes the items have are symmetric under a half turn ``H`` about the vertical
    through the centre of mass, and a grasp line through that vertical puts the second
    contact at ``H`` of the first (``p_1 - c = H (p_0 - c)``, ``n_1 = H n_0``); a vertical
    load is ``H``-invariant. The program's feasible set is convex and ``H``-symmetric, so
    if it holds forces it holds symmetric ones, ``f_1 = H f_0`` and ``tau_1 = tau_0``. Their
    sum balances the load once ``f_{0,z} = L_z / 2``, and their moment has only its vertical
    part left: ``p_x f_y - p_y f_x + tau n_z = 0`` (``p = p_0 - c``). That fixes the torsion
    where ``n_z != 0`` (this runs where the normals tilt), leaving the cone's polygon and the
    torsion bound as half-planes in ``(f_x, f_y)``: feasible, row by row, by eliminating
    ``f_x`` between each pair of them (Fourier-Motzkin) and comparing the bounds left on
    ``f_y``. Hand-written: SciPy and qpsolvers solve one program per call, and a call costs
    more than this whole batch's arithmetic per row.

    Raises:
        ValueError: a load that is not vertical, or contacts without the symmetry (use
            :func:`holds_still` per row).
    """
    p0, n0 = points[0] - com, normals[0]
    half_turn = np.array([-1.0, -1.0, 1.0])
    if abs(load[0]) + abs(load[1]) > 1e-12 * abs(load[2]) or not (
        np.allclose(points[1] - com, half_turn * p0, rtol=0, atol=1e-12)
        and np.allclose(normals[1], half_turn * n0, rtol=0, atol=1e-12)
    ):
        raise ValueError("holds_still_many needs a vertical load and half-turn symmetric contacts")
    w = 0.5 * load[2]
    rows = _cone_rows(n0, mu)  # (N, S, 3): row . f <= 0
    a, b, d = rows[..., 0], rows[..., 1], -rows[..., 2] * w
    # torsion tau = (p_y f_x - p_x f_y) / n_z within +-mu_t (n . f)
    nz = n0[:, 2]
    for sign in (1.0, -1.0):
        ta = sign * p0[:, 1] / nz - mu_t * n0[:, 0]
        tb = -sign * p0[:, 0] / nz - mu_t * n0[:, 1]
        td = mu_t * nz * w
        a = np.column_stack([a, ta])
        b = np.column_stack([b, tb])
        d = np.column_stack([d, td])
    return _feasible_2d(a, b, d, TOLERANCE * abs(w))


def _cone_rows(normals: np.ndarray, mu: float) -> np.ndarray:
    """The half-spaces ``row . f <= 0`` of each normal's polygon of :data:`CONE_SIDES`
    sides around its cone ``|f_t| <= mu f_n``, ``(N, S, 3)``."""
    t1, t2 = _tangents(normals)
    angles = np.linspace(0.0, 2.0 * np.pi, CONE_SIDES, endpoint=False)
    spread = mu / np.cos(np.pi / CONE_SIDES)
    return (
        np.cos(angles)[None, :, None] * t1[:, None, :]
        + np.sin(angles)[None, :, None] * t2[:, None, :]
        - spread * normals[:, None, :]
    )


def _tangents(normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The tangent axes ``(N, 3)`` each normal's polygon (:func:`_cone_rows`) is laid out on."""
    helper = np.where(np.abs(normals[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    t1 = np.cross(normals, helper)
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(normals, t1)


def _feasible_2d(a: np.ndarray, b: np.ndarray, d: np.ndarray, slack: float) -> np.ndarray:
    """Whether each row's half-planes ``a x + b y <= d`` ``(N, M)`` meet, to ``slack``:
    ``x`` eliminated between every pair of opposite signs, then ``y``'s bounds compared."""
    scale = np.hypot(a, b)
    scale = np.where(scale > 0.0, scale, 1.0)
    a, b, d = a / scale, b / scale, d / scale
    up = a[:, :, None] > 1e-12
    down = a[:, None, :] < -1e-12
    pair = up & down  # (N, M, M): i with a_i > 0, j with a_j < 0
    coefficient = a[:, :, None] * b[:, None, :] - a[:, None, :] * b[:, :, None]
    bound = a[:, :, None] * d[:, None, :] - a[:, None, :] * d[:, :, None]
    flat = np.abs(a) <= 1e-12
    c = np.concatenate(
        [np.where(pair, coefficient, 0.0).reshape(len(a), -1), np.where(flat, b, 0.0)], axis=1
    )
    r = np.concatenate(
        [np.where(pair, bound, np.inf).reshape(len(a), -1), np.where(flat, d, np.inf)], axis=1
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        upper = np.min(np.where(c > 1e-12, r / c, np.inf), axis=1)
        lower = np.max(np.where(c < -1e-12, r / c, -np.inf), axis=1)
    level_ok = np.all(np.where(np.abs(c) <= 1e-12, r >= -slack, True), axis=1)
    return (lower <= upper + slack) & level_ok
