r"""The squeeze controller: more squeeze when the grasp slips, within the damage force and
the sensors' range, commanded as a deeper press of both tips through the exact IK.

Every bus period (10 ms), from the filtered F/T readings and the estimator
(:mod:`~hashi_plan.control.estimator`):

- **The carried load.** The sticks carry :math:`\hat F = \hat f_0 + \hat f_1`, so a mass
  :math:`\hat m = -\hat F \cdot g_{eff} / |g_{eff}|^2` against the plan's accelerations,
  smoothed over the periods, :math:`\tilde m \leftarrow \tilde m + a(\hat m - \tilde m)`
  with :math:`a` = :data:`SMOOTHING` (about 35 ms). The vertical load runs along the
  sticks, where only the force channels see it, at 48.8 mN a count: a 9 g grape weighs
  under two counts a sensor.
- **The deficit.** :math:`d = 1 - \tilde m / \bar m`, against the larger of a slow average
  of the carried mass (:data:`REFERENCE_SMOOTHING`, about 0.5 s) and :data:`LIGHTEST` of
  what the plan's own forces carry at this knot (the belief's mass may be 20 % high), at
  most :data:`MASS_SPREAD` times the belief's. An item slipping down the socks is carried
  less than it was; one left on the support at the lift-off less than the plan has it. The
  grasp slips when :math:`d` passes :data:`SLIP_DEFICIT`, or :data:`NOISE_SIGMAS` times the
  smoothed estimate's noise (the sensors' noise and counts) where that is more.
- **The friction use.** :math:`u = \max_i |\hat f_{t,i}| / (\mu \hat f_{n,i})` against the
  belief's friction, smoothed as the load is.
- **The law.** The squeeze target :math:`s` is the plan's squeeze until the lift. At the
  lift-off, where the friction is first loaded and items drop, it is the most allowed,
  :math:`0.9\, s_{max}` (:data:`HEADROOM`; :math:`s_{max}` the least of the damage force and
  the squeeze the sensors' range allows at the touch). Then:

  - while a reading is within :data:`HEADROOM` of its sensor's range it only falls;
  - else it rises by :data:`RAISE` a period while the grasp slips or :math:`u >`
    :data:`NEAR_EDGE`, up to the most;
  - it falls by :data:`LOWER` a period while the grasp is carried (:math:`d <`
    :data:`CARRIED`) with :math:`u <` :data:`RELAXED`, not below the plan's squeeze.
    :data:`RELAXED` is 0.4: the belief's friction may be 2.5 times the truth, and a grasp
    relaxed to a use of 0.4 still holds an item of that friction.
- **The command.** Each tip is pressed :math:`\delta` further along its contact normal than
  the plan has it, with :math:`\delta \leftarrow \delta + g\,(s - \hat f_n)/k`, :math:`k` the
  contact's series stiffness (the item's dent and the rod's bending, the planner's model)
  and :math:`g` = :data:`GAIN`. It is bounded by :math:`0 \le \delta \le \min(0.9\, s_{max}
  - c\, s_{plan},\ k\delta_{prev} + a)/k`: :math:`c` = :data:`SHORTFALL` lets the press make
  up a squeeze that falls short of the plan's (an item resting off the line, or softer),
  and :math:`a` is the squeeze the readings leave room for beyond the present one over the
  plan's knots just ahead (:mod:`~hashi_plan.control.headroom`; negative when a reading is
  past its headroom: the press gives it back). The pressed tip goes through the
  closed-form IK like every other motion.

The same settings for every item (the issue asks for no per-item tuning).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from hashi_plan.control.estimator import estimate_contact
from hashi_plan.control.sensor import SensorModel
from hashi_plan.robot.model import Robot

FloatArray = NDArray[np.float64]

#: The carried-load deficit above which the grasp counts as slipping [1].
SLIP_DEFICIT = 0.15
#: The friction use above which the grasp counts as near its cone's edge [1].
NEAR_EDGE = 0.8
#: Below both of these, the grasp is carried with room to spare [1].
CARRIED, RELAXED = 0.05, 0.4
#: How the squeeze target changes a period when slipping, and when relaxed [1].
RAISE, LOWER = 1.25, 1.0 / 1.02
#: How much of the force limits the controller keeps clear of [1].
HEADROOM = 0.9
#: The fraction of the force error a period turns into press depth [1]. The press and the
#: squeeze it makes close a loop through the servos and the sensors' window, two periods
#: late: :math:`\delta_{k+1} = \delta_k + g\,(s - f_0 - \rho k \delta_{k-2})/k`, with
#: :math:`\rho` the true stiffness over the belief's (0.5-1.5 in the trials). Its poles are
#: the roots of :math:`z^3 - z^2 + g\rho`: stable while :math:`g\rho < 0.618`, and 0.2
#: keeps them within 0.87 of the origin over all of :math:`\rho` (0.23 is the best such
#: bound, 0.85), and stable with a third period's delay too.
GAIN = 0.2
#: The most the carried mass may be over the belief's before it counts as a spike [1].
MASS_SPREAD = 1.3
#: The least share of the plan's carried mass an item may weigh and not count as slipping
#: [1]: the belief's mass may be 20 % high.
LIGHTEST = 0.8
#: The share of a period's carried-mass estimate that enters the smoothed one [1].
SMOOTHING = 0.25
#: The same for the reference the deficit is counted against [1] (about 0.5 s).
REFERENCE_SMOOTHING = 0.02
#: The deficit past which the item counts as mostly gone [1]: no friction is measured then.
GONE = 0.5
#: The periods a carried-mass estimate for a re-plan averages (0.5 s).
MASS_WINDOW = 50
#: The periods back a slipping grasp's friction use is looked for on its cones' edge.
EDGE_WINDOW = 20
#: How many standard deviations of the smoothed estimate's noise a deficit must exceed [1].
NOISE_SIGMAS = 4.0
#: The bus period the controller runs at [s], and so the sensor samples each estimate
#: averages.
PERIOD = 0.01
#: How far short of the plan's the squeeze a grasp achieves may be, and the press make it up
#: [1]: the press reaches at most the most less this share of the plan's squeeze, the
#: measured readings bounding it first (an item resting off the line, or softer).
SHORTFALL = 0.5


def press_step(press: float, error: float, stiffness: float, deepest: float) -> float:
    """The press depth for the next period [m]: ``press`` [m] plus :data:`GAIN` of the
    squeeze ``error`` [N] over the contact's ``stiffness`` [N/m], within 0 and ``deepest``
    [m]."""
    return float(np.clip(press + GAIN * error / stiffness, 0.0, deepest))


@dataclass
class SqueezeController:
    """The controller's state for one grasp.

    Its last period's estimates are kept for the loop's trace: ``normal_forces`` [N],
    ``uses`` [1] (per contact), ``deficit`` [1] and whether it counted as ``slipping``.

    Args:
        robot: the robot.
        squeeze: the plan's squeeze at the lift [N] (where the target starts, and its floor).
        ceiling: the most squeeze allowed [N] (the damage force and the sensors' allowance,
            before :data:`HEADROOM`).
        stiffness: the contact's series stiffness [N/m].
        mu: the belief's friction (without the margin).
        mass: the belief's mass [kg].
        sensor: the sensors (their measuring range, and the counts the estimate weighs).
    """

    robot: Robot
    squeeze: float
    ceiling: float
    stiffness: float
    mu: float
    mass: float
    sensor: SensorModel = field(default_factory=SensorModel)
    target: float = field(init=False)
    press: float = field(init=False, default=0.0)
    smoothed: float | None = field(init=False, default=None)
    lifting: bool = field(init=False, default=False)
    use: float | None = field(init=False, default=None)
    reference: float | None = field(init=False, default=None)
    normal_forces: tuple[float, float] = field(init=False, default=(0.0, 0.0))
    uses: tuple[float, float] = field(init=False, default=(0.0, 0.0))
    deficit: float = field(init=False, default=0.0)
    slipping: bool = field(init=False, default=False)
    carried: float = field(init=False, default=0.0)
    per_kg: FloatArray = field(init=False, default_factory=lambda: np.array([0.0, 0.0, 9.81]))
    recent_uses: deque = field(init=False, default_factory=lambda: deque(maxlen=EDGE_WINDOW))
    recent_masses: deque = field(init=False, default_factory=lambda: deque(maxlen=MASS_WINDOW))

    def __post_init__(self) -> None:
        self.target = self.squeeze

    @property
    def most(self) -> float:
        """The squeeze the target never passes [N]."""
        return HEADROOM * self.ceiling

    def update(
        self,
        joints: FloatArray,
        readings: FloatArray,
        normals: FloatArray,
        gravity: FloatArray,
        planned: float = 0.0,
        allowance: float = np.inf,
        building: float = 0.0,
    ) -> float:
        """One period: from the measured joints ``(2, 3)``, the filtered readings ``(2, 6)``,
        the contact normals (gripper frame) ``(2, 3)``, the apparent gravity (gripper
        frame) ``(3,)``, the mass the plan's forces carry now [kg] and the squeeze that may be
        added to the present one with the sensors within their headroom over the knots ahead
        [N] (negative: to take off; :mod:`~hashi_plan.control.headroom`) and, while the plan's
        own squeeze is still building (just after the lift), that squeeze [N], which the press
        then counts as there: the readings lag it by the servos' and the filter's delay, and
        a press against them would overshoot it. Returns the press depth to command [m]."""
        forces, normal_forces, uses = self._estimate(joints, readings, normals, gravity)
        if not self.lifting:  # the lift-off: the most, until the grasp proves
            self.lifting, self.target = True, self.most
            self.smoothed = self.use = None  # what the support carried is no reference
        slipping = self.slipping = self._slipping(forces, gravity, planned)
        if slipping or planned <= 0.0:  # a slip, or the lift-off still under way: no mass
            self.recent_masses.clear()
        else:
            self.recent_masses.append(self.carried)
        self.normal_forces = (float(normal_forces[0]), float(normal_forces[1]))
        self.uses = (float(uses[0]), float(uses[1]))
        # the friction use, smoothed as the load is (its tangential part is the same load)
        latest = float(np.max(uses)) if np.all(np.isfinite(uses)) else 1.0
        self.use = latest if self.use is None else self.use + SMOOTHING * (latest - self.use)
        self.recent_uses.append(self.use)
        reading = float(np.max(np.abs(readings) / self.sensor.ranges))
        if reading > HEADROOM:  # a sensor near its range: never more, a little less
            self.target = max(self.target * LOWER, self.squeeze)
        elif slipping or self.use > NEAR_EDGE:
            self.target = min(self.target * RAISE, self.most)
        elif self.deficit < CARRIED and self.use < RELAXED:
            self.target = max(self.target * LOWER, self.squeeze)
        error = self.target - max(float(np.mean(normal_forces)), building)
        # the press adds to the plan's own squeeze: together at most the ceiling's share
        deepest = min(self.most - SHORTFALL * self.squeeze, self.press * self.stiffness + allowance)
        deepest = max(0.0, deepest / self.stiffness)
        self.press = press_step(self.press, error, self.stiffness, deepest)
        return self.press

    def carried_mass(self) -> float | None:
        """The item's mass as the grasp carries it [kg], for a re-plan: the mean carried mass
        over the last :data:`MASS_WINDOW` periods, all past the lift-off (the plan's own load
        counting) and not slipping, while it is steady (the smoothed one within
        :data:`CARRIED` of it), off the belief's by more than :data:`NOISE_SIGMAS` times
        the mean's noise, and a mass (within :data:`MASS_SPREAD` of the belief's either way:
        past that it is a slip or a spike); ``None`` otherwise."""
        if len(self.recent_masses) < MASS_WINDOW or self.smoothed is None:
            return None
        mean = float(np.mean(self.recent_masses))
        if mean <= 0.0 or abs(self.smoothed / mean - 1.0) >= CARRIED:
            return None
        # within the mean's own noise of the belief's it says nothing: an edamame's 0.8 g
        # is a sixth of a count, and its estimates, re-planned on, crept up by 0.2 g a time
        noise = self._noise(self.per_kg, 2.0 / (MASS_WINDOW + 1.0))
        if abs(mean - self.mass) <= NOISE_SIGMAS * noise:
            return None
        return mean if self.mass / MASS_SPREAD <= mean <= MASS_SPREAD * self.mass else None

    def slip_friction(self) -> float | None:
        r"""The friction coefficient a slipping grasp has measured [1], for a re-plan. Before
        it slipped it was carried on its cones' edge, where the friction use counted against
        the belief's is the truth's share of it: :math:`\hat\mu = \mu \max u`, the most of
        the smoothed use over the last :data:`EDGE_WINDOW` periods. (Once it slides the use
        falls: the sliding item is carried less.) ``None`` while the grasp does not slip, or
        carries less than :data:`GONE` of the item."""
        if not self.slipping or self.deficit > GONE or not self.recent_uses:
            return None
        edge = max(self.recent_uses)
        return float(edge * self.mu) if np.isfinite(edge) else None

    def replanned(self, squeeze: float, mu: float, mass: float) -> None:
        """Follow a re-plan: its squeeze at the lift [N] (the target's floor, raised to it
        if below), and the belief's friction [1] and mass [kg] it planned with."""
        self.squeeze, self.mu, self.mass = squeeze, mu, mass
        self.target = max(self.target, squeeze)

    def _estimate(self, joints, readings, normals, gravity) -> tuple[list, list, list]:
        """Each contact's estimated force (gripper frame) [N], normal force [N] and friction
        use [1]."""
        forces, normal_forces, uses = [], [], []
        for stick in (0, 1):
            estimate = estimate_contact(
                self.robot, stick, joints[stick], readings[stick], normals[stick], gravity,
                self.mu, self.sensor,
            )  # fmt: skip
            forces.append(estimate.force[0])
            normal_forces.append(estimate.normal[0])
            uses.append(estimate.friction_use[0])
        return forces, normal_forces, uses

    def _slipping(self, forces: list, gravity: FloatArray, planned: float) -> bool:
        """Whether the carried load's deficit says the grasp slips (and keep the deficit)."""
        per_kg = self.per_kg = -np.asarray(gravity)  # the load per kilogram carried [N/kg]
        carried = float(np.sum(forces, axis=0) @ per_kg) / float(per_kg @ per_kg)  # [kg]
        self.carried = carried
        if self.smoothed is None:
            self.smoothed = self.reference = carried
        self.smoothed += SMOOTHING * (carried - self.smoothed)
        self.reference += REFERENCE_SMOOTHING * (carried - self.reference)
        # the item's mass as carried of late, or as the plan carries it now: a lighter item
        # than the belief's is carried less from the start, a slipping one less than it
        # was, one left behind at the lift-off less than the plan has it
        reference = min(max(self.reference, LIGHTEST * planned), MASS_SPREAD * self.mass)
        if reference <= 0.0:
            self.deficit = 0.0
            return False
        self.deficit = 1.0 - self.smoothed / reference
        # a deficit within the estimate's noise is no slip (a light item's load is a count
        # or two of the force channels)
        return self.deficit > max(SLIP_DEFICIT, NOISE_SIGMAS * self._noise(per_kg) / reference)

    def _noise(self, per_kg: FloatArray, averaged: float = SMOOTHING) -> float:
        """The standard deviation of the carried mass from the sensors' noise and counts
        [kg], smoothed by ``averaged`` (the share of a period's estimate that enters it) or,
        for a mean over ``n`` periods, ``averaged = 2 / (n + 1)`` (the same variance): each
        of the two force channels along the load averages a period's samples, each sample
        off by its noise and its rounding (a uniform count)."""
        count = float(self.sensor.resolution[0])
        samples = max(1.0, self.sensor.rate * PERIOD)
        per_period = count * np.hypot(self.sensor.noise, np.sqrt(1.0 / 12.0)) / np.sqrt(samples)
        smoothed = per_period * np.sqrt(2.0) * np.sqrt(averaged / (2.0 - averaged))
        return float(smoothed / np.linalg.norm(per_kg))
