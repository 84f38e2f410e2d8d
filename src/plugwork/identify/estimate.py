"""Joint data -> each unit's identified parameters: friction, inertias, payload.

One regularised least-squares problem over every moving body's ten dynamic parameters and
every joint's viscous and Coulomb friction, the prior being the model's current values
(the catalog's, or an earlier identification). Pinocchio's joint-torque regressor gives the
columns of each joint's lumped body; each catalog body's columns are those times the matrix
that moves it into its joint's frame, so a correction lands on the body (and module) the data
points at, and whatever the data cannot see stays exactly at the prior (the regulariser pulls
only directions the data leaves free). The solution is kept physically consistent: when the
linear solution is not, it is refined in log-Cholesky coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pinocchio as pin

from ..catalog.units import (FRICTION_SMOOTHING, ActuatorEstimate, BodyEstimate, FrictionEstimate, PayloadEstimate,
                             UnitParameters)
from ..catalog.schema import Inertia
from ..errors import IdentificationError
from ..model.robot import RobotModel
from . import friction_model as FM
from .actuators import Calibration
from .filtering import FILTER_HZ, derivatives, judged, near, robot_cycles, settle_samples, smooth, uniform
from .parameters import NAMES, body_of, consistent, from_log_cholesky, log_cholesky, moved, theta_of

#: rows of a joint slower than this are left out: near zero speed friction is stiction, not a curve
MIN_SPEED = 0.05  # rad/s
#: a parameter counts as identified when the data shrinks its prior spread by this factor
IDENTIFIED_SHRINK = 0.5
MIN_SAMPLES = 200
#: a row whose residual exceeds this many times its joint's noise level is an outlier (a bump, a glitch)
OUTLIER = 4.0
#: held-out residuals that differ by less than this (N m, RMS) are the same fit, whatever the statistics say
NOISE_FLOOR_NM = 1e-3


@dataclass
class Dataset:
    """Joint data in the model's joint order, one row per sample (measured torque; positions,
    velocities and accelerations filtered, see from_log)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    spacing: float = 0.0  # s between samples (0: unknown; each sample then counts as independent)
    sign: np.ndarray | None = None  # the direction of motion as the torques saw it: filtered with them
    steady: np.ndarray | None = None  # per joint: no reversal (nor stiction) within the filter's reach

    EVERY: ClassVar[int] = 5  # one usable sample in so many is kept (neighbours say little more)
    LATE: ClassVar[float] = 0.15  # a cycle this far off the period (a fraction of it) is late

    @classmethod
    def from_log(cls, q: np.ndarray, v: np.ndarray, tau: np.ndarray, stamps: np.ndarray, cycles: np.ndarray,
                 period: float, every: int = EVERY, cutoff_hz: float = FILTER_HZ) -> "Dataset":
        """Positions and torques filtered alike without phase lag, velocities and accelerations
        from the filtered positions (identify.filtering), then one sample in `every`. The
        direction of motion that Coulomb friction follows is taken from the drives' velocity
        `v` and goes through the same filter: a torque step at a reversal, smoothed, meets the
        same smoothed step in the regressor (parallel filtering). A sample
        is used only when the cycles before and after it were recorded and on time: around a
        cycle whose data did not come (the drives held) the torque sent is not the torque
        applied, and around a late one the robot moved longer under it; the filter's
        transient also keeps the record's ends and the neighbourhood of a lost cycle out (a
        stalled master's missing periods count as lost: filtering.robot_cycles)."""
        at = robot_cycles(stamps, cycles, period)
        qf = smooth(uniform(q, at), period, cutoff_hz)
        tf = smooth(uniform(tau, at), period, cutoff_hz)
        sign = smooth(uniform(np.tanh(v / FRICTION_SMOOTHING), at), period, cutoff_hz)
        # at a reversal a joint sticks, and its friction is no function of its speed: the filter
        # would carry that into the samples around it
        slow = np.abs(uniform(v, at)) < MIN_SPEED
        edge = settle_samples(period, cutoff_hz)
        steady = np.column_stack([~near(slow[:, k], edge) for k in range(slow.shape[1])])
        v, a = derivatives(qf, period)
        usable = judged(at, cls.on_time(stamps, cycles, period), period, cutoff_hz)
        idx = np.flatnonzero(usable)[::every]
        return cls(qf[idx], v[idx], a[idx], tf[idx], period * every, sign[idx], steady[idx])

    @classmethod
    def on_time(cls, stamps: np.ndarray, cycles: np.ndarray, period: float) -> np.ndarray:
        """The recorded rows whose cycles before and after came, on time: two good intervals
        on each side, as a late cycle disturbs the next one's timing too."""
        steps, gaps = np.diff(cycles), np.diff(stamps)
        good = (steps == 1) & (np.abs(gaps - period) < cls.LATE * period)
        ok = np.zeros(len(cycles), dtype=bool)
        ok[2:-2] = good[:-3] & good[1:-2] & good[2:-1] & good[3:]
        return ok

    @classmethod
    def concat(cls, parts: list["Dataset"]) -> "Dataset":
        """Several excitations' samples as one dataset, in the order they were recorded."""
        def joined(name: str):
            return None if any(getattr(p, name) is None for p in parts) else np.concatenate([getattr(p, name) for p in parts])

        return cls(*(joined(f) for f in ("q", "v", "a", "tau")), parts[0].spacing, joined("sign"), joined("steady"))

    def __len__(self) -> int:
        return len(self.q)

    def moving(self) -> np.ndarray:
        """Per sample and joint: whether its friction is a function of its speed (moving, and
        no reversal within the filter's reach)."""
        fast = np.abs(self.v) > MIN_SPEED
        return fast if self.steady is None else fast & self.steady

    def split(self, held_out: float = 0.25) -> tuple["Dataset", "Dataset"]:
        """The first part to fit, the last to judge the fit on."""
        k = int(len(self) * (1 - held_out))

        def part(rows: slice) -> "Dataset":
            return Dataset(self.q[rows], self.v[rows], self.a[rows], self.tau[rows], self.spacing,
                           None if self.sign is None else self.sign[rows],
                           None if self.steady is None else self.steady[rows])

        return part(slice(None, k)), part(slice(k, None))


@dataclass(frozen=True)
class _Column:
    """One moving body's place in the problem."""

    body: int  # index in robot.bodies.bodies
    joint: int  # Pinocchio joint supporting it
    move: np.ndarray  # 10x10: body frame -> joint frame


@dataclass
class Identification:
    """What identification found: parameters by unit, the fit before and after, what the data determined."""

    units: dict[int, UnitParameters]
    rms_before: np.ndarray  # N m per joint on held-out data, model's values
    rms_after: np.ndarray
    condition: float  # of the prior-scaled regressor over the directions the data determines
    rank: int
    parameters: int
    samples: int
    identified: dict[str, list[str]] = field(default_factory=dict)  # body -> identified parameter names
    friction: dict[str, tuple[float, float]] = field(default_factory=dict)  # joint -> (viscous, coulomb)
    payload: PayloadEstimate | None = None
    still: list[str] = field(default_factory=list)  # joints that did not move: their friction stays the prior
    friction_laws: dict[str, dict[str, float]] = field(default_factory=dict)  # joint -> the chosen law's terms
    verdict: list[str] = field(default_factory=list)  # per joint: better, same or worse than the model (held out)
    rms_change_se: np.ndarray | None = None  # the standard error of that judgement (fraction of the model's MSE)
    noise: np.ndarray | None = None  # N m: each joint's residual noise, its weight in the fit
    stribeck_speed: float | None = None  # rad/s, for the joints whose law has a Stribeck term
    filter_hz: float | None = None  # the low-pass the data went through
    outcome: str = ""  # improved or confirmed (check_fit)
    actuators: Calibration | None = None  # the drives' calibration, when they were calibrated

    def summary(self) -> dict:
        """The fit in figures (what the store keeps beside each unit's parameters)."""
        return {"samples": self.samples, "parameters": self.parameters, "rank": self.rank, "still": self.still,
                "condition_number": self.condition, "outcome": self.outcome, "verdict": self.verdict,
                "rms_before_nm": self.rms_before.tolist(), "rms_after_nm": self.rms_after.tolist()}

    def report(self) -> dict:
        """The result as plain data (report.json, `--json`)."""
        return {
            **self.summary(),
            "identified": self.identified,
            "friction": {j: {"viscous": v, "coulomb": c} for j, (v, c) in self.friction.items()},
            "friction_laws": self.friction_laws,
            "actuators": None if self.actuators is None else {
                "gain": self.actuators.gain.tolist(), "gain_std": self.actuators.gain_std.tolist(),
                "sensor_offset_nm": self.actuators.offset.tolist(), "delay_cycles": self.actuators.delay},
            "stribeck_speed_rad_s": self.stribeck_speed,
            "filter_hz": self.filter_hz,
            "noise_nm": None if self.noise is None else self.noise.tolist(),
            # the held-out judgement's standard error, as a fraction of the model's mean squared residual
            "rms_change_se": None if self.rms_change_se is None else [None if not np.isfinite(x) else float(x)
                                                                       for x in self.rms_change_se],
            "payload": None if self.payload is None else self.payload.model_dump(),
            "units": [u.model_dump() for u in self.units.values()],
        }

    def table(self, joints: tuple[str, ...]) -> str:
        """The fit per joint, for a person."""
        rows = [f"{'joint':<14}{'RMS before N m':>16}{'RMS after N m':>15}{'':>8}{'viscous':>10}{'coulomb':>10}  more terms"]
        verdict = self.verdict or [""] * len(joints)
        for j, b, a, how in zip(joints, self.rms_before, self.rms_after, verdict):
            v, c = self.friction.get(j, (float("nan"), float("nan")))
            law = self.friction_laws.get(j, {})
            more = ", ".join(f"{t} {law[t]:.3g}" for t in ("offset", "stribeck", "load") if t in law)
            rows.append(f"{j:<14}{b:>16.4f}{a:>15.4f}{how:>8}{v:>10.3f}{c:>10.3f}  {more}".rstrip())
        rows.append(f"{self.samples} samples, {self.rank} of {self.parameters} parameter directions determined, "
                    f"condition number {self.condition:.1f}")
        if self.outcome == "confirmed":
            rows.append("confirmed: the model fits the held-out data as well as the identified parameters do "
                        "(within the noise); the model was good already")
        if self.still:
            rows.append(f"did not move (friction and what only they carry left as modelled): {', '.join(self.still)}")
        if self.payload is not None:
            p = self.payload
            rows.append(f"payload {p.mass:.3f} ± {p.mass_std:.3f} kg at {np.round(p.com, 4).tolist()} m (tool frame)")
        return "\n".join(rows)


def _columns(robot: RobotModel) -> list[_Column]:
    model = robot.dynamics.model
    out = []
    for i, b in enumerate(robot.bodies.bodies):
        f = model.frames[model.getFrameId(b.name, pin.FrameType.BODY)]
        if f.parentJoint == 0:
            continue  # welded to the world: no torque ever depends on it
        out.append(_Column(i, f.parentJoint, moved(f.placement.rotation, f.placement.translation)))
    return out


def _prior_sigma(theta: np.ndarray) -> np.ndarray:
    """How far a catalog body may plausibly be off: 10 % of its mass and moments, plus 1 cm of CoM."""
    m = theta[0]
    inertia_scale = np.abs(theta[[4, 6, 9]]).max()
    return np.array([0.1 * m + 1e-3, *(0.1 * np.abs(theta[1:4]) + m * 0.01),
                     *(0.2 * inertia_scale + m * 1e-4 for _ in range(6))])


def _regressor(robot: RobotModel, data: Dataset) -> np.ndarray:
    """(samples·nv) x 10·(njoints-1): Pinocchio's joint-torque regressor, stacked."""
    model = robot.dynamics.model
    d = model.createData()
    n = model.nv
    Y = np.empty((len(data) * n, 10 * (model.njoints - 1)))
    for k in range(len(data)):
        Y[k * n:(k + 1) * n] = pin.computeJointTorqueRegressor(model, d, data.q[k], data.v[k], data.a[k])
    return Y


def _check_motion(data: Dataset) -> np.ndarray:
    """Which joints moved; refuses data that cannot identify anything."""
    if len(data) < MIN_SAMPLES:
        raise IdentificationError(f"{len(data)} samples are too few to identify anything (at least {MIN_SAMPLES}): "
                                  "record a longer excitation")
    moving = np.abs(data.v).max(axis=0) > 2 * MIN_SPEED
    if not moving.any():
        raise IdentificationError(f"no joint moved faster than {2 * MIN_SPEED} rad/s: the data cannot identify anything")
    return moving


def identify(robot: RobotModel, data: Dataset, *, held_out: float = 0.25) -> Identification:
    """Every moving body's inertial parameters and every joint's friction, by unit serial.
    A joint that did not move keeps its friction and the bodies only it would reveal keep
    their prior values (listed in `still`). Each joint's friction law is viscous + Coulomb,
    with the optional terms (identify.friction_model) the held-out data asks for."""
    moving = _check_motion(data)
    fit, test = data.split(held_out)
    cols = _columns(robot)
    bodies = robot.bodies.bodies
    n, T = robot.dof, len(FM.TERMS)
    nb = 10 * len(cols)
    theta0 = np.concatenate([theta_of(bodies[c.body].mass, bodies[c.body].com, bodies[c.body].inertia) for c in cols])
    f0 = np.array([[getattr(j.friction, t) for t in FM.TERMS] for j in robot.joints])  # the model's law: the prior
    viscous, coulomb = f0[:, 0], f0[:, 1]
    fs = np.column_stack([0.5 * viscous + 0.05, 0.5 * coulomb + 0.05, 0.5 * coulomb + 0.05, 0.5 * coulomb + 0.05,
                          np.full(n, 0.05)])
    x0 = np.concatenate([theta0, f0.ravel()])
    sigma0 = np.concatenate([*(_prior_sigma(theta0[10 * k:10 * k + 10]) for k in range(len(cols))), fs.ravel()])
    # the friction terms' lower bounds: an offset has either sign, the others are friction
    lower = np.tile([0.0, 0.0, -np.inf, 0.0, 0.0], n)
    armature = np.array([j.armature for j in robot.joints])

    def bodies_part(d: Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        Yj = _regressor(robot, d)
        Yb = np.hstack([Yj[:, 10 * (c.joint - 1):10 * c.joint] @ c.move for c in cols])
        keep = (d.moving()).ravel()
        return Yb, (d.tau - armature * d.a).ravel(), keep, np.tile(np.arange(n), len(d))

    Yf, yf, kf, jf = bodies_part(fit)
    Yt, yt, kt, jt = bodies_part(test)

    def design(Yb, d: Dataset, speed: float) -> np.ndarray:
        return np.hstack([Yb, FM.columns(d.v, d.tau, speed, d.sign)])

    def solve(active: np.ndarray, speed: float, passes: int = 4):
        """The weighted, regularised least squares over the `active` parameters, rows whose
        residual is an outlier (beyond OUTLIER noise levels) left out; the rest stay at the
        prior. `passes`: solves, each with the noise levels of the one before (a trial of a
        term needs two)."""
        A = design(Yf, fit, speed)[kf][:, active]
        y, rows = yf[kf], jf[kf]
        use = np.ones(len(y), dtype=bool)
        noise = np.full(n, 0.05)  # N m, refined from the residuals
        for k in range(passes):
            w = 1.0 / noise[rows[use]]
            H = np.vstack([A[use] * w[:, None], np.diag(1.0 / sigma0[active])])
            rhs = np.concatenate([y[use] * w, x0[active] / sigma0[active]])
            # the normal equations: the prior makes them well posed, and they cost a tenth of an SVD
            xa = np.linalg.solve(H.T @ H, H.T @ rhs)
            if k == passes - 1:
                break
            r = A @ xa - y
            noise = np.array([max(1e-3, float(np.sqrt(np.mean(r[use & (rows == j)] ** 2)))) if (use & (rows == j)).any()
                              else 0.05 for j in range(n)])
            if k >= 1:  # once the noise levels are known: outliers out
                use = np.abs(r) <= OUTLIER * noise[rows]
        x = x0.copy()
        x[active] = xa
        return x, H, rhs, A[use] * (1.0 / noise[rows[use]])[:, None], noise

    def squared(x: np.ndarray, speed: float) -> np.ndarray:
        r = design(Yt, test, speed) @ x - yt
        return np.where(kt, r**2, np.nan)

    # viscous + Coulomb everywhere, then each optional term where it is significantly better
    # the model's own terms stay (an earlier identification chose them)
    has = (f0 != 0) | (np.arange(T) < len(FM.BASE))
    active = np.concatenate([np.ones(nb, dtype=bool), has.ravel()])
    terms = {j: [t for t, on in zip(FM.TERMS, has[j]) if on] for j in range(n)}
    prior_stribeck = [j.friction.stribeck_velocity for j in robot.joints if j.friction.stribeck]
    speed = prior_stribeck[0] if prior_stribeck else FM.STRIBECK_SPEEDS[1]
    x, *_ = solve(active, speed, passes=2)
    current = squared(x, speed)
    correlation = _correlation(data)
    for t, term in enumerate(FM.TERMS[2:], start=2):
        trial = active.copy()
        for j in np.flatnonzero(moving):
            trial[nb + T * j + t] = True
        if (trial == active).all():
            continue
        speeds = FM.STRIBECK_SPEEDS if term == "stribeck" and not prior_stribeck else (speed,)
        tried = [(np.nansum(e := squared(solve(trial, s, passes=2)[0], s)), s, e) for s in speeds]
        _, s_best, e_term = min(tried, key=lambda c: c[0])
        kept = False
        for j in np.flatnonzero(moving):
            rows = (jt == j) & kt
            if term not in terms[j] and FM.better(e_term[rows], current[rows], correlation):
                active[nb + T * j + t] = True
                terms[j].append(term)
                kept = True
        if kept:
            speed = s_best if term == "stribeck" else speed
            x, *_ = solve(active, speed, passes=2)
            current = squared(x, speed)
    x, H, rhs, Aw, noise = solve(active, speed)
    xa = _physical(x[active], H, rhs, len(cols), np.concatenate([np.full(nb, -np.inf), lower])[active])
    x[active] = xa
    std = np.zeros(len(x))  # the posterior spread; nothing for the terms left out
    std[active] = np.sqrt(np.maximum(np.diag(np.linalg.pinv(H.T @ H)), 0))

    # what the data determines: singular values of the prior-scaled regressor
    sv = np.linalg.svd(np.linalg.qr(Aw * sigma0[active], mode="r"), compute_uv=False)  # R has A's singular values
    rank = int((sv > 1e-6 * sv[0]).sum())
    condition = float(sv[0] / sv[rank - 1]) if rank else float("inf")
    if rank == 0:
        raise IdentificationError("the data determines no parameter: the joints did not excite the model")

    before, after = squared(x0, speed), squared(x, speed)

    def rms(e: np.ndarray) -> np.ndarray:
        return np.array([float(np.sqrt(np.nanmean(e[jt == j]))) if (kt & (jt == j)).any() else float("nan")
                         for j in range(n)])

    result = Identification({}, rms(before), rms(after), condition, rank, int(active.sum()),
                            len(data), still=[j.name for j, m in zip(robot.joints, moving) if not m])
    result.verdict, result.rms_change_se = _verdict(before, after, jt, kt, n, correlation, noise)
    result.noise = noise
    result.stribeck_speed = speed
    result.filter_hz = FILTER_HZ
    units: dict[int, dict] = {}
    codes = {m.serial: m.description.identifier.product_code for m in robot.modules.modules}
    for k, c in enumerate(cols):
        b = bodies[c.body]
        th = x[10 * k:10 * k + 10]
        m, com, I = body_of(th)
        sd = std[10 * k:10 * k + 10]
        ident = tuple(name for name, a, b0 in zip(NAMES, sd, sigma0[10 * k:10 * k + 10]) if a < IDENTIFIED_SHRINK * b0)
        result.identified[b.name] = list(ident)
        est = BodyEstimate(part=b.part, mass=m, com=tuple(com), std=tuple(map(float, sd)), identified=ident,
                           inertia=Inertia(ixx=I[0, 0], iyy=I[1, 1], izz=I[2, 2], ixy=I[0, 1], ixz=I[0, 2], iyz=I[1, 2]))
        units.setdefault(b.serial, {"bodies": []})["bodies"].append(est)
    for k, j in enumerate(robot.joints):
        if not moving[k]:
            continue  # its friction stays what the model has
        at = nb + T * k
        # a term the bounds brought to nothing is no term
        terms[k] = [t for i, t in enumerate(FM.TERMS) if t in terms[k] and (t in FM.BASE or abs(x[at + i]) > 1e-9)]
        values = {term: float(x[at + t]) for t, term in enumerate(FM.TERMS) if term in terms[k]}
        spread = {term: float(std[at + t]) for t, term in enumerate(FM.TERMS) if term in terms[k]}
        values["viscous"], values["coulomb"] = max(0.0, values["viscous"]), max(0.0, values["coulomb"])
        result.friction[j.name] = (values["viscous"], values["coulomb"])
        result.friction_laws[j.name] = values
        units.setdefault(j.serial, {"bodies": []})["friction"] = FrictionEstimate(
            viscous=values["viscous"], coulomb=values["coulomb"], viscous_std=spread["viscous"],
            coulomb_std=spread["coulomb"], terms=tuple(terms[k]), offset=values.get("offset", 0.0),
            offset_std=spread.get("offset", 0.0), stribeck=values.get("stribeck", 0.0),
            stribeck_std=spread.get("stribeck", 0.0), stribeck_velocity=speed if "stribeck" in terms[k] else None,
            load=values.get("load", 0.0), load_std=spread.get("load", 0.0))
    result.units = {s: UnitParameters(serial=s, product_code=codes[s], bodies=tuple(u["bodies"]),
                                      friction=u.get("friction")) for s, u in units.items()}
    return result


def _correlation(data: Dataset) -> int:
    """Samples per independent one: the filter makes neighbours alike over half its period."""
    return max(1, int(round(1.0 / (2 * FILTER_HZ * data.spacing)))) if data.spacing else 1


def _verdict(before: np.ndarray, after: np.ndarray, joints: np.ndarray, kept: np.ndarray, n: int,
             correlation: int, noise: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Per joint: "better", "same" or "worse", by the paired change of the held-out squared
    residuals against its standard error; and that error, as a fraction of the model's own
    mean squared residual. "Worse" needs more: the held-out RMS must also have grown by more
    than the joint's own residual noise (`noise`, N m). With thousands of samples of a quiet
    world (a perfect catalog, no sensor noise) a change of a few thousandths of a N m is
    statistically certain and means nothing, and a refusal throws the whole run away."""
    verdict, se_rel = [], np.full(n, np.nan)
    for j in range(n):
        rows = kept & (joints == j)
        if not rows.any():
            verdict.append("same")
            continue
        d = after[rows] - before[rows]
        se = float(np.std(d, ddof=1)) / np.sqrt(max(1.0, rows.sum() / correlation)) if rows.sum() > 1 else 0.0
        base = max(float(np.mean(before[rows])), 1e-12)
        se_rel[j] = se / base
        mean = float(np.mean(d))
        tolerance = max(FM.SIGNIFICANCE * se, NOISE_FLOOR_NM**2)
        grown = np.sqrt(np.mean(after[rows])) - np.sqrt(base)
        verdict.append("better" if mean < -tolerance else "worse" if mean > tolerance and grown > noise[j] else "same")
    return verdict, se_rel


def with_actuators(result: Identification, robot: RobotModel, calibration: Calibration) -> Identification:
    """The result with each moving joint unit's drive calibration (identify.actuators): its
    torque gain, and its sensor's offset taken out of the friction law's offset (what is
    left of it is friction, one direction rubbing more)."""
    units = dict(result.units)
    for k, j in enumerate(robot.joints):
        unit = units.get(j.serial)
        if unit is None or unit.friction is None:
            continue
        # the sent torque was already divided by the model's gain: the new gain is the product
        gain = float(calibration.gain[k] * j.torque_gain)
        actuator = ActuatorEstimate(gain=min(1.99, max(0.51, gain)), gain_std=float(calibration.gain_std[k]),
                                    sensor_offset=float(calibration.offset[k]), delay_cycles=calibration.delay)
        friction = unit.friction
        if "offset" in friction.terms:
            friction = friction.model_copy(update={"offset": friction.offset - actuator.sensor_offset})
            result.friction_laws[j.name]["offset"] = friction.offset
        units[j.serial] = unit.model_copy(update={"actuator": actuator, "friction": friction})
    result.units = units
    result.actuators = calibration
    return result


def _physical(x: np.ndarray, H: np.ndarray, rhs: np.ndarray, n_bodies: int, lower: np.ndarray) -> np.ndarray:
    """x if every body is physically consistent and every friction term above its `lower`
    bound; else the best such x near it (log-Cholesky coordinates for the bodies)."""
    thetas = [x[10 * k:10 * k + 10] for k in range(n_bodies)]
    floor = lower[10 * n_bodies:]
    if all(consistent(t, 1e-12) for t in thetas) and (x[10 * n_bodies:] >= floor).all():
        return x
    from scipy.optimize import least_squares

    # the same least squares on H's triangular factor: as many rows as parameters, not samples
    Q, H = np.linalg.qr(H)
    rhs = Q.T @ rhs
    if all(consistent(t, 1e-12) for t in thetas):  # only friction beyond its bounds: a linear problem
        from scipy.optimize import lsq_linear

        upper = np.full(len(x), np.inf)
        fixed = lsq_linear(H, rhs, bounds=(np.concatenate([np.full(10 * n_bodies, -np.inf), floor]), upper)).x
        if all(consistent(fixed[10 * k:10 * k + 10], 1e-12) for k in range(n_bodies)):
            return fixed

    start = []
    for k, t in enumerate(thetas):
        start.append(log_cholesky(t) if consistent(t, 1e-12) else log_cholesky(_nearest_consistent(t)))
    fr = np.maximum(x[10 * n_bodies:], floor)

    def unpack(z):
        th = [from_log_cholesky(z[10 * k:10 * k + 10]) for k in range(n_bodies)]
        return np.concatenate([*th, z[10 * n_bodies:]])

    def residual(z):
        return H @ unpack(z) - rhs

    def jac(z):
        J = np.zeros((len(z), len(z)))
        for k in range(n_bodies):
            zk = z[10 * k:10 * k + 10]
            base = from_log_cholesky(zk)
            for i in range(10):
                e = zk.copy()
                e[i] += 1e-7
                J[10 * k:10 * k + 10, 10 * k + i] = (from_log_cholesky(e) - base) / 1e-7
        J[10 * n_bodies:, 10 * n_bodies:] = np.eye(len(fr))
        return H @ J

    z0 = np.concatenate([*start, fr])
    lower = np.concatenate([np.full(10 * n_bodies, -np.inf), floor])
    sol = least_squares(residual, z0, jac=jac, bounds=(lower, np.inf), method="trf", max_nfev=50,
                        tr_solver="lsmr")  # iterative: a dense SVD per step costs more at this size
    return unpack(sol.x)


def _nearest_consistent(theta: np.ndarray) -> np.ndarray:
    """The pseudo-inertia's eigenvalues raised to a small positive floor."""
    from .parameters import from_pseudo, pseudo_inertia

    w, V = np.linalg.eigh(pseudo_inertia(theta))
    return from_pseudo((V * np.maximum(w, 1e-6 * max(w.max(), 1e-9))) @ V.T)


def check_fit(result: Identification) -> str:
    """"improved" when the result fits the held-out data significantly better than the model
    on some joint, "confirmed" when on none (the model was good already: beyond the noise,
    nothing to improve); refused when it fits significantly worse on any joint (bad data: a
    bus that lost many cycles, a robot pushed during the excitation)."""
    worse = [k for k, v in enumerate(result.verdict) if v == "worse"]
    if worse:
        raise IdentificationError(
            "the identified parameters fit the held-out data worse than the model's own on joint(s) "
            + ", ".join(str(k + 1) for k in worse) + f" (RMS {np.round(result.rms_after[worse], 3).tolist()} against "
            f"{np.round(result.rms_before[worse], 3).tolist()} N m, beyond the noise): nothing was stored; excite again")
    return "improved" if "better" in result.verdict else "confirmed"


def identify_payload(robot: RobotModel, data: Dataset) -> Identification:
    """A load held by the tool, everything else as the model has it (a tool picked up or
    changed): its bodies, and its joints' friction (identified, else the catalog's; identify
    the units first on drives that compensate their own friction)."""
    _check_motion(data)
    tool = next((c.tool for c in robot.chains if c.tool), None)
    if tool is None:
        raise IdentificationError("this robot has no end effector to hold a payload")
    col = next(c for c in _columns(robot) if robot.bodies.bodies[c.body].name == tool)
    fit, test = data.split()
    model = robot.dynamics.model
    d = model.createData()
    law = np.array([[getattr(j.friction, t) for t in FM.TERMS] for j in robot.joints]).ravel()
    speeds = [j.friction.stribeck_velocity for j in robot.joints if j.friction.stribeck]

    def design(ds: Dataset):
        Yj = _regressor(robot, ds)
        A = Yj[:, 10 * (col.joint - 1):10 * col.joint] @ col.move
        known = np.array([pin.rnea(model, d, ds.q[k], ds.v[k], ds.a[k]) for k in range(len(ds))]).ravel()
        friction = FM.columns(ds.v, ds.tau, speeds[0] if speeds else 1.0, ds.sign) @ law
        y = ds.tau.ravel() - known - friction
        keep = ds.moving().ravel()
        return A[keep], y[keep], np.tile(np.arange(model.nv), len(ds))[keep]

    A, y, fit_rows = design(fit)
    sigma = np.array([5.0, 0.5, 0.5, 0.5, *(0.05,) * 6])  # a payload is anything from nothing to several kg
    H = np.vstack([A / 0.05, np.diag(1 / sigma)])
    rhs = np.concatenate([y / 0.05, np.zeros(10)])
    x = np.linalg.lstsq(H, rhs, rcond=None)[0]
    std = np.sqrt(np.diag(np.linalg.pinv(H.T @ H)))
    if x[0] <= 0.01:
        raise IdentificationError(f"no payload found: identified mass {x[0]:.4f} kg (± {std[0] * 0.05:.4f})")
    At, yt, rows = design(test)
    n = robot.dof

    def squared(xx):
        return (At @ xx - yt) ** 2

    def rms(xx):
        e = squared(xx)
        return np.array([float(np.sqrt(np.mean(e[rows == k]))) for k in range(n)])

    s = np.linalg.svd(A * sigma, compute_uv=False)
    rank = int((s > 1e-6 * s[0]).sum())
    r = A @ x - y
    scale = float(np.sqrt(np.mean(r**2))) / 0.05  # the posterior spread at the residual's level
    payload = PayloadEstimate(mass=float(x[0]), com=tuple(map(float, x[1:4] / x[0])), mass_std=float(std[0] * scale))
    tool_body = robot.bodies.bodies[col.body]
    code = next(m.description.identifier.product_code for m in robot.modules.modules if m.serial == tool_body.serial)
    unit = UnitParameters(serial=tool_body.serial, product_code=code, payload=payload)
    out = Identification({tool_body.serial: unit}, rms(np.zeros(10)), rms(x), float(s[0] / s[rank - 1]), rank, 10,
                         len(data), payload=payload)
    noise = np.array([float(np.sqrt(np.mean(r[fit_rows == k] ** 2))) if (fit_rows == k).any() else 0.0 for k in range(n)])
    out.verdict, out.rms_change_se = _verdict(squared(np.zeros(10)), squared(x), rows, np.ones(len(rows), dtype=bool),
                                              n, _correlation(data), noise)
    return out

