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

from ..catalog.units import FRICTION_SMOOTHING, BodyEstimate, friction_torque, FrictionEstimate, PayloadEstimate, UnitParameters
from ..catalog.schema import Inertia
from ..errors import IdentificationError
from ..model.robot import RobotModel
from .parameters import NAMES, body_of, consistent, from_log_cholesky, log_cholesky, moved, theta_of

#: rows of a joint slower than this are left out: near zero speed friction is stiction, not a curve
MIN_SPEED = 0.05  # rad/s
#: a parameter counts as identified when the data shrinks its prior spread by this factor
IDENTIFIED_SHRINK = 0.5
MIN_SAMPLES = 200


@dataclass
class Dataset:
    """Joint data in the model's joint order, one row per sample (commanded torque, as applied)."""

    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray

    EVERY: ClassVar[int] = 5  # one usable sample in so many is kept (neighbours say little more)
    LATE: ClassVar[float] = 0.15  # a cycle this far off the period (a fraction of it) is late

    @classmethod
    def from_log(cls, q: np.ndarray, v: np.ndarray, tau: np.ndarray, stamps: np.ndarray, cycles: np.ndarray,
                 period: float, every: int = EVERY) -> "Dataset":
        """Accelerations from consecutive velocities (one period apart: the drives sample on
        their own clock), then one sample in `every`. A sample is used only when the cycles
        before and after it were recorded and on time: around a cycle whose data did not come
        (the drives held) the torque sent is not the torque applied, and around a late one
        the robot moved longer under it."""
        steps, gaps = np.diff(cycles), np.diff(stamps)
        good = (steps == 1) & (np.abs(gaps - period) < cls.LATE * period)
        # two good intervals on each side: a late cycle disturbs the next one's timing too
        ok = np.zeros(len(q), dtype=bool)
        ok[2:-2] = good[:-3] & good[1:-2] & good[2:-1] & good[3:]
        idx = np.flatnonzero(ok)[::every]
        a = (v[idx + 1] - v[idx]) / period
        return cls(q[idx], v[idx], a, tau[idx])

    @classmethod
    def concat(cls, parts: list["Dataset"]) -> "Dataset":
        """Several excitations' samples as one dataset, in the order they were recorded."""
        return cls(*(np.concatenate([getattr(p, f) for p in parts]) for f in ("q", "v", "a", "tau")))

    def __len__(self) -> int:
        return len(self.q)

    def split(self, held_out: float = 0.25) -> tuple["Dataset", "Dataset"]:
        """The first part to fit, the last to judge the fit on."""
        k = int(len(self) * (1 - held_out))
        return (Dataset(self.q[:k], self.v[:k], self.a[:k], self.tau[:k]),
                Dataset(self.q[k:], self.v[k:], self.a[k:], self.tau[k:]))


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

    def summary(self) -> dict:
        """The fit in figures (what the store keeps beside each unit's parameters)."""
        return {"samples": self.samples, "parameters": self.parameters, "rank": self.rank, "still": self.still,
                "condition_number": self.condition,
                "rms_before_nm": self.rms_before.tolist(), "rms_after_nm": self.rms_after.tolist()}

    def report(self) -> dict:
        """The result as plain data (report.json, `--json`)."""
        return {
            **self.summary(),
            "identified": self.identified,
            "friction": {j: {"viscous": v, "coulomb": c} for j, (v, c) in self.friction.items()},
            "payload": None if self.payload is None else self.payload.model_dump(),
            "units": [u.model_dump() for u in self.units.values()],
        }

    def table(self, joints: tuple[str, ...]) -> str:
        """The fit per joint, for a person."""
        rows = [f"{'joint':<14}{'RMS before N m':>16}{'RMS after N m':>15}{'viscous':>10}{'coulomb':>10}"]
        for j, b, a in zip(joints, self.rms_before, self.rms_after):
            v, c = self.friction.get(j, (float("nan"), float("nan")))
            rows.append(f"{j:<14}{b:>16.4f}{a:>15.4f}{v:>10.3f}{c:>10.3f}")
        rows.append(f"{self.samples} samples, {self.rank} of {self.parameters} parameter directions determined, "
                    f"condition number {self.condition:.1f}")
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


def _friction_columns(data: Dataset) -> np.ndarray:
    """(samples·nv) x 2·nv: viscous v and smoothed Coulomb tanh(v/vs), each joint its own rows."""
    N, n = data.v.shape
    F = np.zeros((N, n, 2 * n))
    idx = np.arange(n)
    F[:, idx, 2 * idx] = data.v
    F[:, idx, 2 * idx + 1] = np.tanh(data.v / FRICTION_SMOOTHING)
    return F.reshape(N * n, 2 * n)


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
    their prior values (listed in `still`)."""
    moving = _check_motion(data)
    fit, test = data.split(held_out)
    cols = _columns(robot)
    bodies = robot.bodies.bodies
    n = robot.dof
    theta0 = np.concatenate([theta_of(bodies[c.body].mass, bodies[c.body].com, bodies[c.body].inertia) for c in cols])
    f0 = np.array([[j.viscous, j.coulomb] for j in robot.joints]).ravel()
    x0 = np.concatenate([theta0, f0])
    sigma0 = np.concatenate([*(_prior_sigma(theta0[10 * k:10 * k + 10]) for k in range(len(cols))),
                             0.5 * f0 + 0.05])

    def design(d: Dataset) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        Yj = _regressor(robot, d)
        Yb = np.hstack([Yj[:, 10 * (c.joint - 1):10 * c.joint] @ c.move for c in cols])
        A = np.hstack([Yb, _friction_columns(d)])
        armature = np.array([j.armature for j in robot.joints])
        y = (d.tau - armature * d.a).ravel()
        keep = (np.abs(d.v) > MIN_SPEED).ravel()
        return A, y, keep

    A, y, keep = design(fit)
    A, y = A[keep], y[keep]
    joint_of_row = np.tile(np.arange(n), len(fit))[keep]
    noise = np.full(n, 0.05)  # N m, refined from the residuals
    for _ in range(2):
        w = 1.0 / noise[joint_of_row]
        H = np.vstack([A * w[:, None], np.diag(1.0 / sigma0)])
        rhs = np.concatenate([y * w, x0 / sigma0])
        x = np.linalg.lstsq(H, rhs, rcond=None)[0]
        r = A @ x - y
        noise = np.array([max(1e-3, float(np.sqrt(np.mean(r[joint_of_row == k] ** 2)))) if (joint_of_row == k).any()
                          else 0.05 for k in range(n)])
    w = 1.0 / noise[joint_of_row]
    H = np.vstack([A * w[:, None], np.diag(1.0 / sigma0)])
    rhs = np.concatenate([y * w, x0 / sigma0])
    x = np.linalg.lstsq(H, rhs, rcond=None)[0]
    x = _physical(x, H, rhs, len(cols))
    post = np.linalg.pinv(H.T @ H)
    std = np.sqrt(np.maximum(np.diag(post), 0))

    # what the data determines: singular values of the prior-scaled regressor
    s = np.linalg.svd((A * w[:, None]) * sigma0, compute_uv=False)
    rank = int((s > 1e-6 * s[0]).sum())
    condition = float(s[0] / s[rank - 1]) if rank else float("inf")
    if rank == 0:
        raise IdentificationError("the data determines no parameter: the joints did not excite the model")

    At, yt, kt = design(test)
    rt = np.tile(np.arange(n), len(test))

    def rms(xx):
        r = At @ xx - yt
        return np.array([float(np.sqrt(np.mean(r[kt & (rt == k)] ** 2))) if (kt & (rt == k)).any() else float("nan")
                         for k in range(n)])

    result = Identification({}, rms(x0), rms(x), condition, rank, len(x), len(data),
                            still=[j.name for j, m in zip(robot.joints, moving) if not m])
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
    off = 10 * len(cols)
    for k, j in enumerate(robot.joints):
        if not moving[k]:
            continue  # its friction stays what the model has
        v, cf = max(0.0, x[off + 2 * k]), max(0.0, x[off + 2 * k + 1])
        result.friction[j.name] = (float(v), float(cf))
        units.setdefault(j.serial, {"bodies": []})["friction"] = FrictionEstimate(
            viscous=v, coulomb=cf, viscous_std=float(std[off + 2 * k]), coulomb_std=float(std[off + 2 * k + 1]))
    result.units = {s: UnitParameters(serial=s, product_code=codes[s], bodies=tuple(u["bodies"]),
                                      friction=u.get("friction")) for s, u in units.items()}
    return result


def _physical(x: np.ndarray, H: np.ndarray, rhs: np.ndarray, n_bodies: int) -> np.ndarray:
    """x if every body is physically consistent; else the best consistent one near it
    (log-Cholesky coordinates for the bodies, friction kept non-negative)."""
    thetas = [x[10 * k:10 * k + 10] for k in range(n_bodies)]
    if all(consistent(t, 1e-12) for t in thetas) and (x[10 * n_bodies:] >= 0).all():
        return x
    from scipy.optimize import least_squares

    start = []
    for k, t in enumerate(thetas):
        start.append(log_cholesky(t) if consistent(t, 1e-12) else log_cholesky(_nearest_consistent(t)))
    fr = np.maximum(x[10 * n_bodies:], 0.0)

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
    lower = np.concatenate([np.full(10 * n_bodies, -np.inf), np.zeros(len(fr))])
    sol = least_squares(residual, z0, jac=jac, bounds=(lower, np.inf), method="trf", max_nfev=50)
    return unpack(sol.x)


def _nearest_consistent(theta: np.ndarray) -> np.ndarray:
    """The pseudo-inertia's eigenvalues raised to a small positive floor."""
    from .parameters import from_pseudo, pseudo_inertia

    w, V = np.linalg.eigh(pseudo_inertia(theta))
    return from_pseudo((V * np.maximum(w, 1e-6 * max(w.max(), 1e-9))) @ V.T)


def check_fit(result: Identification) -> None:
    """Refuse a result that would make the model worse on held-out data (bad data: a bus
    that lost many cycles, a robot pushed during the excitation)."""
    worse = [k for k, (b, a) in enumerate(zip(result.rms_before, result.rms_after)) if a > b]
    if worse:
        raise IdentificationError(
            "the identified parameters fit the held-out data worse than the model's own on joint(s) "
            + ", ".join(str(k + 1) for k in worse) + f" (RMS {np.round(result.rms_after[worse], 3).tolist()} against "
            f"{np.round(result.rms_before[worse], 3).tolist()} N m): nothing was stored; excite again")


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
    viscous = np.array([j.viscous for j in robot.joints])
    coulomb = np.array([j.coulomb for j in robot.joints])

    def design(ds: Dataset):
        Yj = _regressor(robot, ds)
        A = Yj[:, 10 * (col.joint - 1):10 * col.joint] @ col.move
        known = np.array([pin.rnea(model, d, ds.q[k], ds.v[k], ds.a[k]) for k in range(len(ds))])
        y = (ds.tau - known - friction_torque(viscous, coulomb, ds.v)).ravel()
        keep = (np.abs(ds.v) > MIN_SPEED).ravel()
        return A[keep], y[keep], np.tile(np.arange(model.nv), len(ds))[keep]

    A, y, _ = design(fit)
    sigma = np.array([5.0, 0.5, 0.5, 0.5, *(0.05,) * 6])  # a payload is anything from nothing to several kg
    H = np.vstack([A / 0.05, np.diag(1 / sigma)])
    rhs = np.concatenate([y / 0.05, np.zeros(10)])
    x = np.linalg.lstsq(H, rhs, rcond=None)[0]
    std = np.sqrt(np.diag(np.linalg.pinv(H.T @ H)))
    if x[0] <= 0.01:
        raise IdentificationError(f"no payload found: identified mass {x[0]:.4f} kg (± {std[0] * 0.05:.4f})")
    At, yt, rows = design(test)
    n = robot.dof

    def rms(xx):
        r = At @ xx - yt
        return np.array([float(np.sqrt(np.mean(r[rows == k] ** 2))) for k in range(n)])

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
    return out

