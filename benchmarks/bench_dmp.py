"""DMP quality and speed on real, synthetic and simulated segments, against movement_primitives.

    python benchmarks/bench_dmp.py [--sets mocap6,synthetic,sim] [--repeats 3] [--seed 0]
                                   [--sim-cache DIR] [--sweep]

Three sets of segments, each fitted and planned by every contender in the same run:

- ``mocap6``: the 38 true segments (maximal runs of one human label) of the six CMU recordings
  in ``../shared/data/mocap6`` (12 joint angles in degrees, 10 Hz, 18-108 rows; real human
  movement, cut out of continuous exercise, so most segments start and end moving);
- ``synthetic``: 40 random 3-D movements in metres at 10 Hz (a minimum-jerk reach plus one to four
  smooth bumps, 1-10 s; every second one cut out of a longer movement, so it starts and ends
  moving), with 0.3 mm of noise;
- ``sim``: the demonstrator's true phases (reach, descend, grasp, lift, ...) of pick-and-place
  demonstrations recorded in MuJoCo (``demoskill.sim.pickplace``: the 5 demonstration
  configurations and 5 random ones), 8-D poses x y z qx qy qz qw gripper at 10 Hz, 3-20 rows.
  MuJoCo runs once per configuration; the recordings are cached in ``--sim-cache``
  (default a folder in the system's temporary directory).

Metrics per segment, reported as the median and the worst over the segments of a set (and per
length: short <= 15 rows, medium 16-50, long > 50):

- reproduction: the plan from the demonstrated start to the demonstrated goal at the
  demonstration's own sample times, RMS over the samples of the Euclidean error, in % of the
  segment's extent (the norm of its per-dimension ranges); for poses the position part, the
  orientation angle in degrees and the gripper;
- goal error: distance of the plan's last sample to its goal, for the demonstrated goal and for 4
  goals moved by up to 10 cm per axis (mocap6: 10 % of the extent per axis; orientations also
  turned by up to 0.3 rad, gripper goals moved by up to 0.1), in % of the extent and in mm;
  the requirement is max(1 mm, 0.1 % of the extent); final speed (units/s) and plan duration /
  demonstration duration;
- time per fit and per plan (median, ms) and its ratio to movement_primitives' (the machine may
  be shared: absolute times are rough, ratios from the same run are what compare).

``--sweep`` prints instead the measurements the defaults were chosen from (``docs/dmp.md``): for
each candidate setting, the same metrics on the *decision* segments (mocap6 subject 13,
synthetic seed ``--seed``, sim demo1-demo3) and on the *check* segments (mocap6 subject 14,
synthetic seed ``--seed + 1``, sim demo4, demo5 and the random configurations), plus, for the
synthetic set, the error of the plan between the samples (planned at 100 Hz against the true
movement).

Results, with the git commit and versions, go to ``benchmarks/results/`` (ignored by git).
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import itertools  # noqa: E402
import json  # noqa: E402
import platform  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

import demoskill  # noqa: E402
from _common import git_commit  # noqa: E402
from demoskill.dmp import DMP, MIN_SEGMENT_ROWS, DMPWarning, PoseDMP  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
MOCAP6 = ROOT.parent / "shared" / "data" / "mocap6"
RESULTS = ROOT / "benchmarks" / "results"
RATE = 10.0
#: Length bins (rows): short, medium, long.
BINS = (("short", 0, 15), ("medium", 16, 50), ("long", 51, 10**9))
N_GOALS = 4
GOAL_SHIFT = 0.10  # metres per axis (mocap6: fraction of the extent)
TURN = 0.3  # radians
GRIP_SHIFT = 0.1


# ----------------------------------------------------------------------------- segments


@dataclass
class Segment:
    """One segment: times from 0 (n,), values (n, d); ``truth(t)`` the noiseless movement."""

    set: str
    name: str
    times: np.ndarray
    values: np.ndarray
    pose: bool = False
    metric: bool = True  # metres (else degrees: no mm requirement)
    truth: Callable[[np.ndarray], np.ndarray] | None = None
    group: str = "decide"
    cut: bool = False  # cut out of a longer movement: starts and ends moving

    @property
    def rows(self) -> int:
        return len(self.times)


def mocap6_segments() -> list[Segment]:
    """The true segments of mocap6: maximal runs of one label; subject 13 decides, 14 checks."""
    from demoskill.io import load_demonstrations

    out = []
    for demo in load_demonstrations(MOCAP6 / "demos"):
        labels = np.loadtxt(MOCAP6 / "labels" / f"{demo.name}.dat", dtype=int)
        row = 0
        for k, (label, run) in enumerate(itertools.groupby(labels)):
            n = len(list(run))
            times = demo.times[row : row + n] - demo.times[row]
            name = f"{demo.name} segment {k} (label {label})"
            group = "decide" if demo.name.startswith("13") else "check"
            out.append(
                Segment(
                    "mocap6", name, times, demo.values[row : row + n], False, False, None, group
                )
            )
            row += n
    return out


def synthetic_segments(seed: int, n: int = 40, noise: float = 3e-4) -> list[Segment]:
    """Random poses at 10 Hz; every second segment cut out of a longer movement.

    Position (m) and rotation vector (rad, up to about 1 rad from the start) are each a
    minimum-jerk reach plus one to four smooth bumps; the gripper closes along a minimum-jerk
    profile in every other segment and stays half open in the others. Positions get ``noise``
    (m), orientations ``noise`` rad.
    """
    rng = np.random.default_rng(seed)
    base = Rotation.from_quat([0.0, 1.0, 0.0, 0.0])  # hand pointing down
    out = []
    for i in range(n):
        position = _random_path(rng, 0.5, 0.15)
        turn = _random_path(rng, 0.8, 0.3, start_scale=0.0)
        close_at = rng.uniform(0.2, 0.6)
        closes = i % 4 in (0, 3)
        total = rng.uniform(1.0, 10.0)
        a, b = (0.0, 1.0) if i % 2 == 0 else sorted(rng.uniform(0.0, 1.0, 2))
        b = min(1.0, max(b, a + 0.2))
        rows = max(2, round(total * (b - a) * RATE) + 1)
        times = np.arange(rows) / RATE

        def truth(t, position=position, a=a, total=total):
            return position(a + np.asarray(t) / total)

        u = a + times / total
        rotation = Rotation.from_rotvec(turn(u) + rng.normal(scale=noise, size=(rows, 3)))
        ramp = np.clip((u - close_at) / 0.3, 0.0, 1.0)
        gripper = 0.08 - 0.07 * (10 * ramp**3 - 15 * ramp**4 + 6 * ramp**5) if closes else 0.04
        values = np.column_stack(
            [
                truth(times) + rng.normal(scale=noise, size=(rows, 3)),
                (rotation * base).as_quat(),
                np.broadcast_to(gripper, (rows,)),
            ]
        )
        kind = "cut" if i % 2 else "rest to rest"
        name = f"seed {seed} #{i} ({kind})"
        out.append(Segment("synthetic", name, times, values, True, truth=truth, cut=i % 2 == 1))
    return out


def _random_path(
    rng: np.random.Generator, reach: float, bump: float, start_scale: float = 0.3
) -> Callable[[np.ndarray], np.ndarray]:
    """``x0 + A mj(u) + Σ_k b_k sin²(k π u)``: 3-D, one to four bumps, ``|A_i| <= reach``."""
    n_bumps = int(rng.integers(1, 5))
    start = rng.normal(scale=start_scale, size=3) if start_scale else np.zeros(3)
    amplitude = rng.choice([-1, 1], size=3) * rng.uniform(0.1 * reach, reach, size=3)
    bumps = rng.uniform(-bump, bump, size=(n_bumps, 3))

    def path(u):
        u = np.asarray(u, dtype=float)
        mj = 10 * u**3 - 15 * u**4 + 6 * u**5
        wiggle = np.sin(np.pi * np.outer(u, np.arange(1, n_bumps + 1))) ** 2 @ bumps
        return start + np.outer(mj, amplitude) + wiggle

    return path


def sim_segments(cache: Path) -> list[Segment]:
    """The true phases of the simulated pick-and-place demonstrations (recorded once, cached)."""
    from demoskill.io import load_demonstration, save_demonstration
    from demoskill.preprocess import preprocess_paper
    from demoskill.sim.pickplace import PickPlace

    task = PickPlace()
    configs = task.demonstration_configurations() + task.random_configurations(5, seed=16)
    cache.mkdir(parents=True, exist_ok=True)
    out = []
    for config in configs:
        path = cache / f"{config.name}.npz"
        if not path.exists():  # the raw 100 Hz recording, preprocessed as learn does (10 Hz)
            print(f"recording {config.name} in MuJoCo (cached in {cache})", flush=True)
            raw = task.scripted_demonstration(config)
            save_demonstration(preprocess_paper([raw])[0], path)
        demo = load_demonstration(path)
        group = "decide" if config.name in ("demo1", "demo2", "demo3") else "check"
        phases = demo.metadata["phases"]
        for k, phase in enumerate(phases):
            last = k == len(phases) - 1
            inside = (demo.times >= phase["start"] - 1e-9) & (
                (demo.times < phase["end"] - 1e-9) | last
            )
            rows = np.flatnonzero(inside)
            times = demo.times[rows] - demo.times[rows[0]]
            name = f"{config.name} {phase['name']}"
            out.append(Segment("sim", name, times, demo.values[rows], True, True, None, group))
    return out


# ----------------------------------------------------------------------------- contenders


@dataclass
class Contender:
    """How one library fits a segment and plans it (to a goal, or the demonstrated one)."""

    name: str
    fit: Callable[[Segment], Any]
    plan: Callable[[Any, Segment, np.ndarray | None], tuple[np.ndarray, np.ndarray]]
    peer: bool = False
    settings: dict[str, Any] = field(default_factory=dict)


def demoskill_contender(name: str, arrival: str = "blend", **settings: Any) -> Contender:
    def fit(seg: Segment) -> Any:
        cls = PoseDMP if seg.pose else DMP
        return cls(**settings).fit(seg.times, seg.values, name=seg.name)

    def plan(model: Any, seg: Segment, goal: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        trajectory = model.plan(goal=goal, arrival=arrival)
        return trajectory.positions, trajectory.velocities

    return Contender(name, fit, plan, settings={"arrival": arrival, **settings})


def mp_contender(name: str, weights: Callable[[Segment], int]) -> Contender:
    """movement_primitives' DMP (CartesianDMP + a 1-D DMP for poses), the paper's form."""

    def fit(seg: Segment) -> Any:
        from movement_primitives.dmp import DMP as MPDMP
        from movement_primitives.dmp import CartesianDMP

        t, x = seg.times, seg.values
        common = {
            "execution_time": float(t[-1]),
            "dt": float(t[1] - t[0]),
            "n_weights_per_dim": weights(seg),
            "smooth_scaling": True,  # the paper's -K (g - x0) s term
        }
        if not seg.pose:
            model = MPDMP(n_dims=x.shape[1], **common)
            model.imitate(t, x)
            return (model,)
        pose = CartesianDMP(**common)
        pose.imitate(t, np.column_stack([x[:, :3], _wxyz(x[:, 3:7])]))
        gripper = MPDMP(n_dims=1, **common)
        gripper.imitate(t, x[:, 7:8])
        return pose, gripper

    def plan(model: Any, seg: Segment, goal: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        if not seg.pose:
            if goal is not None:
                model[0].configure(goal_y=goal)
            t, y = model[0].open_loop()
        else:
            pose, gripper = model
            if goal is not None:
                pose.configure(goal_y=np.r_[goal[:3], _wxyz(goal[None, 3:7])[0]])
                gripper.configure(goal_y=goal[7:8])
            t, y7 = pose.open_loop()
            _, yg = gripper.open_loop()
            y = np.column_stack([y7[:, :3], _xyzw(y7[:, 3:7]), yg[: len(y7)]])
        velocity = np.gradient(y, t, axis=0)
        return y, velocity

    return Contender(name, fit, plan, peer=True)


def _wxyz(q: np.ndarray) -> np.ndarray:
    return np.column_stack([q[:, 3], q[:, :3]])


def _xyzw(q: np.ndarray) -> np.ndarray:
    return np.column_stack([q[:, 1:4], q[:, 0]])


def default_contenders() -> list[Contender]:
    return [
        demoskill_contender("demoskill (defaults)"),
        demoskill_contender("demoskill, paper's stop (spring, 1 %)", arrival="spring"),
        demoskill_contender("demoskill, paper's forcing fit", fit_method="forcing"),
        mp_contender("movement_primitives (10 weights)", lambda seg: 10),
        mp_contender("movement_primitives (weights = rows)", lambda seg: seg.rows),
    ]


# ----------------------------------------------------------------------------- metrics


def moved_goals(seg: Segment, rng: np.random.Generator) -> np.ndarray:
    """``N_GOALS`` goals around the demonstrated one (see the module)."""
    goal = seg.values[-1]
    if not seg.pose:
        scale = GOAL_SHIFT if seg.metric else GOAL_SHIFT * _extent(seg.values)
        return goal + rng.uniform(-scale, scale, size=(N_GOALS, goal.shape[0]))
    out = np.repeat(goal[None], N_GOALS, axis=0)
    out[:, :3] += rng.uniform(-GOAL_SHIFT, GOAL_SHIFT, size=(N_GOALS, 3))
    turn = Rotation.from_rotvec(rng.uniform(-1, 1, size=(N_GOALS, 3)) * TURN / np.sqrt(3))
    out[:, 3:7] = (turn * Rotation.from_quat(goal[3:7])).as_quat()
    out[:, 7] += rng.uniform(-GRIP_SHIFT, GRIP_SHIFT, size=N_GOALS)
    return out


def _extent(x: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(x, axis=0)))


def _aligned(y: np.ndarray, n: int) -> np.ndarray:
    """The first ``n`` samples of a plan, holding its last sample if it is shorter."""
    if len(y) < n:
        y = np.vstack([y, np.repeat(y[-1:], n - len(y), axis=0)])
    return y[:n]


def _angles(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return (Rotation.from_quat(p) * Rotation.from_quat(q).inv()).magnitude()


def measure(contender: Contender, seg: Segment, goals: np.ndarray, repeats: int) -> dict:
    """Every metric of one contender on one segment (fit and plan timed over ``repeats``)."""
    fit_s, plan_s = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        model = contender.fit(seg)
        fit_s.append(time.perf_counter() - start)
        start = time.perf_counter()
        y, v = contender.plan(model, seg, None)
        plan_s.append(time.perf_counter() - start)
    row = {"segment": seg.name, "rows": seg.rows, "cut": seg.cut}
    row.update({"fit_ms": 1e3 * np.median(fit_s), "plan_ms": 1e3 * np.median(plan_s)})
    row.update(_quality(seg, y, v, seg.values[-1], "demo"))
    row["duration"] = (len(y) - 1) / (seg.rows - 1)
    moved = [_quality(seg, *contender.plan(model, seg, g), g, "moved") for g in goals]
    for key in moved[0]:
        row[key] = max(m[key] for m in moved)
    row["repro"] = _reproduction(seg, y)
    if seg.pose:
        row.update(_pose_reproduction(seg, y))
    if not contender.peer:
        row["basis_per_row"] = (model.position_dmp_ if seg.pose else model).n_basis_ / seg.rows
        if seg.truth is not None:
            row["between"] = _between(model, seg)
    return row


def _position(seg: Segment, y: np.ndarray) -> np.ndarray:
    return y[:, :3] if seg.pose else y


def _reproduction(seg: Segment, y: np.ndarray) -> float:
    x = _position(seg, seg.values)
    error = _aligned(_position(seg, y), seg.rows) - x
    return 100 * float(np.sqrt(np.mean(np.sum(error**2, axis=1)))) / max(_extent(x), 1e-12)


def _pose_reproduction(seg: Segment, y: np.ndarray) -> dict:
    """Position (mm), orientation (degrees and % of its extent) and gripper errors (RMS)."""
    y = _aligned(y, seg.rows)
    angles = _angles(y[:, 3:7], seg.values[:, 3:7])
    turned = _angles(seg.values[:, 3:7], seg.values[:1, 3:7]).max()
    gripper = y[:, 7] - seg.values[:, 7]
    position = np.sqrt(np.mean(np.sum((y[:, :3] - seg.values[:, :3]) ** 2, axis=1)))
    return {
        "repro_mm": 1e3 * float(position),
        "repro_deg": float(np.degrees(np.sqrt(np.mean(angles**2)))),
        "repro_rot_pct": 100 * float(np.sqrt(np.mean(angles**2)) / max(turned, 1e-12)),
        "repro_grip": float(np.sqrt(np.mean(gripper**2))),
    }


def _quality(seg: Segment, y: np.ndarray, v: np.ndarray, goal: np.ndarray, tag: str) -> dict:
    extent = max(_extent(_position(seg, seg.values)), 1e-12)
    miss = float(np.linalg.norm(_position(seg, y)[-1] - _position(seg, goal[None])[0]))
    out = {
        f"{tag}_goal_pct": 100 * miss / extent,
        f"{tag}_goal_mm": 1e3 * miss if seg.metric else float("nan"),
        f"{tag}_speed": float(np.linalg.norm(_position(seg, v)[-1])),
        f"{tag}_ok": float(miss <= max(1e-3 if seg.metric else 0.0, 1e-3 * extent) + 1e-12),
    }
    if seg.pose:
        out[f"{tag}_goal_deg"] = float(np.degrees(_angles(y[-1:, 3:7], goal[None, 3:7])[0]))
        out[f"{tag}_goal_grip"] = float(abs(y[-1, 7] - goal[7]))
    if tag == "moved":
        out["moved_duration"] = (len(y) - 1) / (seg.rows - 1)
    return out


def _between(model: Any, seg: Segment) -> float:
    """RMS error of the plan at 100 Hz against the true movement, % of the extent."""
    trajectory = model.plan(dt=0.01)
    times = np.arange(0.0, seg.times[-1] + 1e-9, 0.01)
    truth = seg.truth(times)
    error = _aligned(_position(seg, trajectory.positions), len(times)) - truth
    return 100 * float(np.sqrt(np.mean(np.sum(error**2, axis=1)))) / _extent(truth)


def evaluate(contenders: list[Contender], segments: list[Segment], repeats: int, seed: int):
    rng = np.random.default_rng(seed)
    goals = [moved_goals(seg, rng) for seg in segments]
    results = {}
    for contender in contenders:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", DMPWarning)  # short segments, counted below
            contender.plan(contender.fit(segments[0]), segments[0], None)  # warm-up
            results[contender.name] = [
                measure(contender, seg, g, repeats) for seg, g in zip(segments, goals, strict=True)
            ]
    return results


# ----------------------------------------------------------------------------- tables


def _stats(rows: list[dict], key: str) -> tuple[float, float]:
    values = np.array([r[key] for r in rows if key in r and np.isfinite(r[key])])
    if values.size == 0:
        return float("nan"), float("nan")
    return float(np.median(values)), float(values.max())


def _cell(rows: list[dict], key: str, width: int = 16) -> str:
    med, worst = _stats(rows, key)
    return " " + f"{f'{med:.3g}/{worst:.3g}':>{width - 1}s}"


def print_table(title: str, segments: list[Segment], results: dict[str, list[dict]]) -> None:
    """Two tables per set: reproduction (by length), then arrival and time."""
    pose, metric = segments[0].pose, segments[0].metric
    rows_range = f"{min(s.rows for s in segments)}-{max(s.rows for s in segments)}"
    print(f"\n== {title}: {len(segments)} segments of {rows_range} rows (median/worst)")
    bins = [
        (f"{label} ({sum(low <= s.rows <= high for s in segments)})", low, high)
        for label, low, high in BINS
        if any(low <= s.rows <= high for s in segments)
    ]
    extra = [
        ("rep mm", "repro_mm"),
        ("rep deg", "repro_deg"),
        ("rep rot %", "repro_rot_pct"),
        ("rep grip", "repro_grip"),
    ]
    extra = extra if pose else []
    between = any(s.truth is not None for s in segments)
    head = f"{'reproduction, % of extent':40s}{'all':>16s}"
    head += "".join(f"{label:>16s}" for label, _, _ in bins)
    head += "".join(f"{label:>16s}" for label, _ in extra)
    head += f"{'between, rest':>16s}{'between, cut':>16s}" if between else ""
    print(head)
    print("-" * len(head))
    for name, rows in results.items():
        line = f"{name:40s}{_cell(rows, 'repro')}"
        for _, low, high in bins:
            chosen = [r for r, seg in zip(rows, segments, strict=True) if low <= seg.rows <= high]
            line += _cell(chosen, "repro")
        line += "".join(_cell(rows, key) for _, key in extra)
        if between:
            for cut in (False, True):
                chosen = [
                    r
                    for r, seg in zip(rows, segments, strict=True)
                    if seg.rows >= MIN_SEGMENT_ROWS and seg.cut == cut
                ]
                line += _cell(chosen, "between")
        print(line)
    columns = [("goal %", "demo_goal_pct"), ("moved %", "moved_goal_pct")]
    if metric:
        columns += [("goal mm", "demo_goal_mm"), ("moved mm", "moved_goal_mm")]
    if pose:
        columns += [("moved deg", "moved_goal_deg"), ("moved grip", "moved_goal_grip")]
    columns += [("end speed", "moved_speed"), ("T / T_demo", "moved_duration")]
    head = f"{'arrival':40s}" + "".join(f"{c:>16s}" for c, _ in columns)
    head += f"{'ok %':>6s}{'fit ms':>8s}{'plan ms':>9s}{'fit x':>7s}{'plan x':>7s}"
    print(head)
    print("-" * len(head))
    peer = next(name for name in results if name.startswith("movement_primitives"))
    base_fit = _stats(results[peer], "fit_ms")[0]
    base_plan = _stats(results[peer], "plan_ms")[0]
    for name, rows in results.items():
        line = f"{name:40s}" + "".join(_cell(rows, key) for _, key in columns)
        ok = 100 * np.mean([min(r["demo_ok"], r["moved_ok"]) for r in rows])
        fit, plan = _stats(rows, "fit_ms")[0], _stats(rows, "plan_ms")[0]
        line += f"{ok:6.0f}{fit:8.2f}{plan:9.2f}{base_fit / fit:7.2f}{base_plan / plan:7.2f}"
        print(line)
    print(
        "ok %: segments whose plans (demonstrated and moved goals) all end within max(1 mm, "
        "0.1 % of the extent); x: movement_primitives' (10 weights) median time / this one's"
    )
    if between:
        print(
            f"between: plan at 100 Hz against the true movement, segments of >= "
            f"{MIN_SEGMENT_ROWS} rows, rest to rest or cut out of a longer movement (planned "
            f"from rest, a cut segment cannot follow its moving start in the first interval)"
        )


# ----------------------------------------------------------------------------- sweep


def sweep_contenders() -> list[Contender]:
    """The settings the defaults were chosen among (docs/dmp.md)."""
    out = [
        demoskill_contender(f"fit_tolerance={tol}", fit_tolerance=tol)
        for tol in (0.01, 0.005, 0.002, 0.001)
    ]
    out += [
        demoskill_contender("basis=rbf", basis="rbf"),
        demoskill_contender("fit_method=forcing", fit_method="forcing"),
        demoskill_contender("convergence=0.9", convergence=0.9),
        demoskill_contender("convergence=0.99", convergence=0.99),
        demoskill_contender("regularization=1e-6", regularization=1e-6),
    ]
    return out


def print_sweep(label: str, segments: list[Segment], results: dict[str, list[dict]]) -> None:
    print(f"\n== {label}: {len(segments)} segments")
    head = (
        f"{'setting':24s}{'repro %':>16s}{'between, rest':>16s}{'moved T/τ':>16s}"
        f"{'moved %':>16s}{'N/rows':>16s}{'fit ms':>8s}{'plan ms':>8s}"
    )
    print(head)
    print("-" * len(head))
    for name, rows in results.items():
        line = f"{name:24s}"
        resolved = [
            r
            for r, seg in zip(rows, segments, strict=True)
            if not seg.cut and seg.rows >= MIN_SEGMENT_ROWS
        ]
        line += _cell(rows, "repro") + _cell(resolved, "between")
        for key in ("moved_duration", "moved_goal_pct", "basis_per_row"):
            line += _cell(rows, key)
        line += f"{_stats(rows, 'fit_ms')[0]:8.2f}{_stats(rows, 'plan_ms')[0]:8.2f}"
        print(line)


# ----------------------------------------------------------------------------- main


def load_sets(names: list[str], seed: int, cache: Path, sweep: bool) -> dict[str, list[Segment]]:
    sets: dict[str, list[Segment]] = {}
    if "mocap6" in names:
        if (MOCAP6 / "demos").is_dir():
            sets["mocap6"] = mocap6_segments()
        else:
            print(f"mocap6 not found at {MOCAP6}: skipped")
    if "synthetic" in names:
        sets["synthetic"] = synthetic_segments(seed)
        if sweep:
            for seg in (check := synthetic_segments(seed + 1)):
                seg.group = "check"
            sets["synthetic"] += check
    if "sim" in names:
        sets["sim"] = sim_segments(cache)
    return sets


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sets", default="mocap6,synthetic,sim")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--sim-cache", type=Path, default=Path(tempfile.gettempdir()) / "demoskill-bench-dmp-sim"
    )
    parser.add_argument("--sweep", action="store_true", help="the measurements behind the defaults")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    import movement_primitives  # noqa: F401  (fail early without the [bench] extra)

    sets = load_sets(args.sets.split(","), args.seed, args.sim_cache, args.sweep)
    report: dict[str, Any] = {}
    for set_name, segments in sets.items():
        if args.sweep:
            contenders = sweep_contenders()
            for group in ("decide", "check"):
                chosen = [s for s in segments if s.group == group]
                results = evaluate(contenders, chosen, 1, args.seed)
                print_sweep(f"{set_name}, {group} segments", chosen, results)
                report[f"{set_name}/{group}"] = results
        else:
            results = evaluate(default_contenders(), segments, args.repeats, args.seed)
            print_table(set_name, segments, results)
            report[set_name] = results
    out = args.out or RESULTS / ("bench_dmp_sweep.json" if args.sweep else "bench_dmp.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(
        json.dumps(
            {
                "commit": git_commit(),
                "python": platform.python_version(),
                "numpy": np.__version__,
                "demoskill": demoskill.__version__,
                "args": {k: str(v) for k, v in vars(args).items()},
                "results": report,
            },
            indent=1,
            default=float,
        )
    )
    print(f"\nwritten {out}")


if __name__ == "__main__":
    main()
