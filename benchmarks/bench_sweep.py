"""Cost of one BP-AR-HMM sweep: the compute floor, each move's share, this version against a
baseline commit measured in the same run, and how the cost grows with rows and skills.

    python benchmarks/bench_sweep.py [--baseline REF] [--burn 150] [--sweeps 100]
                                     [--rounds 3] [--scaling] [--no-baseline]
                                     [--min-duration STEPS]

*Start state.* mocap6 (6 demonstrations, 2064 AR steps, D = 12), normalised as ``BPARHMM``
does, and one chain of this version run ``--burn`` sweeps from seed 0; its state (features,
modes, AR parameters, transition weights, hyperparameters) is saved so that both versions
start every repeat from the very same state with the same seed.

*Model.* The plain BP-AR-HMM (arrays carry no times), or with ``--min-duration 5`` the
minimum duration ``demoskill segment`` applies to mocap6 (0.5 s at 10 Hz): start state,
sweeps, trace and floor all with it (then the baseline must be a commit that has the setting,
7044c5f or later).

*Versions.* The baseline (``--baseline``, default the commit before this sampler work) is
extracted with ``git archive`` into a temporary folder and run as a subprocess with that
folder first on ``PYTHONPATH``; this version likewise. The two alternate, ``--rounds`` times
each, so that a change in the machine's load hits both; the table gives the medians.

*What is timed* (process CPU time, BLAS limited to one thread, one core):

- the floor: the numba log-likelihood matrix of all rows and skills plus every forward pass a
  sweep must make (per demonstration one for its current skills, one per shared-feature flip
  candidate, the forward filter and backward draw of FFBS, one birth), with the version's
  fastest kernels (the sweep's flips may cost less than their share of it: a candidate's
  pass stops, or never starts, once a bound shows it cannot be accepted);
- each move of ``sampler.sweep`` (its module-level functions wrapped with a timer) over
  ``--sweeps`` sweeps from the start state, and the whole sweep including the per-sweep
  bookkeeping of ``run_chain`` (the log-likelihood trace);
- with ``--scaling``: this version alone on synthetic data (:func:`demoskill.segment.
  synthetic.sample_bparhmm`, D = 12, every demonstration owning 6 skills, the chain started at
  the planted skills) at 1x, 10x and 100x mocap6's rows with 12 skills, and at mocap6's rows
  with 6, 12, 24 and 48 skills (more, shorter demonstrations), each size in a fresh process:
  CPU ms per sweep, per row and per row and skill, and the peak resident memory of the
  process (``ru_maxrss``).

Results, with the git commits and versions, go to ``benchmarks/results/`` (ignored by git).
Timings on a shared machine are noisy: say so when you quote them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from _common import environment, git

ROOT = Path(__file__).resolve().parents[1]


def _shared_data() -> Path:
    """``../shared/data`` beside the repository, or beside the main checkout when this is a
    git worktree (``git worktree add`` elsewhere)."""
    here = ROOT.parent / "shared" / "data"
    if here.is_dir():
        return here
    try:
        common = Path(git("rev-parse", "--path-format=absolute", "--git-common-dir"))
    except (OSError, subprocess.CalledProcessError):
        return here
    main = common.parent.parent / "shared" / "data"
    return main if main.is_dir() else here


MOCAP6 = _shared_data() / "mocap6"
RESULTS = ROOT / "benchmarks" / "results"
#: main before the sweep rework of issue 14 was merged (its sampler is that of c62ad5f).
DEFAULT_BASELINE = "7124cc6"

#: Rows of the table: a label and the names in ``demoskill.segment.sampler`` whose calls it
#: times (the first that exists in a version is wrapped).
MOVES = (
    ("eta refresh (sweep start)", ("refresh_eta",)),
    ("log-likelihood matrix", ("skill_log_likelihoods",)),
    ("known-skill flips", ("sample_known_features",)),
    ("shared flips", ("sample_shared_features",)),
    ("births/deaths", ("sample_unique_features",)),
    ("FFBS", ("sample_modes",)),
    ("statistics", ("compute_stats",)),
    ("split-merge", ("split_merge",)),
    ("eta, theta, hyper (one kernel)", ("update_parameters",)),
    ("eta", ("sample_eta",)),
    ("theta", ("sample_theta_all",)),
    ("hyperparameters", ("sample_hyper",)),
    ("log-likelihood trace", ("log_likelihood",)),
)


# -- shared by both processes ------------------------------------------------------------------
def mocap6_arrays() -> list[np.ndarray]:
    """mocap6, normalised as ``BPARHMM`` does (first differences to unit variance)."""
    from demoskill.io import load_demonstrations
    from demoskill.preprocess import DifferenceNormalizer

    demos = list(load_demonstrations(MOCAP6 / "demos"))
    normalizer = DifferenceNormalizer("lever").fit(demos)
    return [normalizer.transform(np.asarray(d.values, float)) for d in demos]


def _cpu() -> float:
    return time.process_time()


# -- the worker (runs inside the version being measured) -------------------------------------
def _make_state(saved: dict, data):
    from demoskill.segment import state as state_module

    offsets = saved["mode_offsets"]
    modes = [saved["modes"][offsets[i] : offsets[i + 1]].copy() for i in range(len(offsets) - 1)]
    state = state_module.ChainState(
        features=saved["features"].copy(),
        modes=modes,
        A=saved["A"].copy(),
        Sigma=saved["Sigma"].copy(),
        eta=[e.copy() for e in saved["eta"]],
        gamma=float(saved["gamma"]),
        alpha=float(saved["alpha"]),
        kappa=float(saved["kappa"]),
        c=float(saved["c"]),
    )
    state.stats = _stats(state, data)
    return state


def _stats(state, data):
    from demoskill.segment import state as state_module

    try:
        return state_module.compute_stats(state, data)
    except TypeError:
        return state_module.compute_stats(state, data.Y, data.X)


def _trace_every(settings) -> int:
    return int(getattr(settings, "trace_every", 1))


def floor_ms(state, data, repeats: int = 20, d: int = 1) -> float:
    """CPU ms of the log-likelihood matrix and the forward passes of one sweep: per demo one
    for its skills, one per shared-feature flip candidate, FFBS and one birth, with the
    version's kernels."""
    import importlib.util

    from demoskill.segment import kernels

    new = importlib.util.find_spec("demoskill.segment.forward") is not None
    if new:
        from demoskill.segment import forward as fw
    else:
        fw = kernels
    F = state.features
    K = F.shape[1]
    candidates = []
    for i in range(state.n_demos):
        others = F.sum(axis=0) - F[i]
        cand = [k for k in np.flatnonzero(others > 0) if not (F[i, k] and F[i].sum() == 1)]
        candidates.append(np.array(cand, dtype=np.int64))
    birth_eta = [np.ones((K + 1, K + 1)) for _ in range(state.n_demos)]
    best = np.inf
    for _ in range(repeats):
        start = _cpu()
        if new:
            log_lik = kernels.ar_log_likelihoods(data.design, state.A, state.L_sigma)
        else:
            log_lik = kernels.ar_log_likelihoods(data.Y, data.X, state.A, state.L_sigma)
        lik, shift = fw.scaled_likelihoods(log_lik)
        for i in range(state.n_demos):
            sl = data.demo_slice(i)
            rows, lik_i, shift_i = log_lik[sl], lik[sl], shift[sl]
            eta = state.eta[i]
            active = np.flatnonzero(F[i])
            trans = fw.transition_matrix(eta, active)
            if new:
                extra = (fw.message_width(K + 1, d),) if d > 1 else (K + 1,)
                messages = np.empty((rows.shape[0], *extra))
                none = np.empty((0, 0))
                dur = (d,) if d > 1 else ()
                fw.forward_scaled(lik_i, shift_i, rows, eta, active, messages, *dur)
                for k in candidates[i]:
                    trial = F[i].copy()
                    trial[k] = not trial[k]
                    fw.forward_scaled(lik_i, shift_i, rows, eta, np.flatnonzero(trial), none, *dur)
                fw.backward_sample(messages, trans, np.full(rows.shape[0], 0.5), *dur)
            else:
                fw.forward_log_likelihood_scaled(lik_i, shift_i, rows, eta, active)
                for k in candidates[i]:
                    trial = F[i].copy()
                    trial[k] = not trial[k]
                    fw.forward_log_likelihood_scaled(
                        lik_i, shift_i, rows, eta, np.flatnonzero(trial)
                    )
                alpha, _ = fw.forward_filter(np.ascontiguousarray(rows[:, active]), trans)
                fw.backward_sample(alpha, trans, np.full(alpha.shape[0], 0.5))
            with_new = np.concatenate([rows, rows[:, :1]], axis=1)
            fw.forward_log_likelihood(with_new, birth_eta[i], np.append(active, K), *dur)
        best = min(best, _cpu() - start)
    return 1e3 * best


_DEPTH = [0]


def _wrap(module, name: str, totals: dict, label: str) -> None:
    """Time the calls of ``module.name`` under ``label``; a call made inside another timed
    call counts for the outer one only (the trace computes its own likelihood matrix)."""
    inner = getattr(module, name)

    def timed(*args, **kwargs):
        _DEPTH[0] += 1
        start = _cpu()
        try:
            return inner(*args, **kwargs)
        finally:
            _DEPTH[0] -= 1
            if _DEPTH[0] == 0:
                totals[label] = totals.get(label, 0.0) + _cpu() - start

    setattr(module, name, timed)


def run_worker(args: argparse.Namespace) -> int:
    from threadpoolctl import threadpool_limits

    from demoskill.segment import sampler
    from demoskill.segment.ardata import make_ar_data
    from demoskill.segment.mniw import MNIWPrior

    saved = dict(np.load(args.state, allow_pickle=False))
    saved["eta"] = [saved["eta"][i] for i in range(saved["eta"].shape[0])]
    lengths = saved["lengths"]
    arrays = np.split(saved["values"], np.cumsum(lengths)[:-1])
    data = make_ar_data(arrays, 1)
    settings = _settings(sampler, MNIWPrior.from_data(arrays, 1), args.min_duration)
    out = {"floor_ms": [], "sweep_ms": [], "moves_ms": [], "n_skills_end": []}
    with threadpool_limits(limits=1):
        # warm-up: numba caches and first calls of every path
        state = _make_state(saved, data)
        warm = np.random.default_rng(0)
        for _ in range(10):
            sampler.sweep(state, data, settings, warm)
            _trace(sampler, state, data, args.min_duration)
        floor_ms(_make_state(saved, data), data, repeats=2, d=args.min_duration)
        totals: dict[str, float] = {}
        for label, names in MOVES:
            for name in names:
                if hasattr(sampler, name):
                    _wrap(sampler, name, totals, label)
                    break
        every = _trace_every(settings)
        for repeat in range(args.repeats):
            out["floor_ms"].append(floor_ms(_make_state(saved, data), data, d=args.min_duration))
            state = _make_state(saved, data)
            rng = np.random.default_rng(1000 + repeat)
            totals.clear()
            start = _cpu()
            for it in range(args.sweeps):
                sampler.sweep(state, data, settings, rng)
                if (it + 1) % every == 0 or it + 1 == args.sweeps:
                    _trace(sampler, state, data, args.min_duration)
            elapsed = _cpu() - start
            out["sweep_ms"].append(1e3 * elapsed / args.sweeps)
            out["moves_ms"].append({k: 1e3 * v / args.sweeps for k, v in totals.items()})
            out["n_skills_end"].append(int(state.n_skills))
    Path(args.out).write_text(json.dumps(out))
    return 0


def run_scaling_worker(args: argparse.Namespace) -> int:
    """One size of the scaling benchmark (this version only), in its own process."""
    import resource

    from threadpoolctl import threadpool_limits

    from demoskill.segment import sampler
    from demoskill.segment.ardata import make_ar_data
    from demoskill.segment.mniw import MNIWPrior
    from demoskill.segment.synthetic import sample_bparhmm

    n_demos, rows, skills = args.size
    # every demo owns OWNED consecutive skills, shifted by 3 per demo: skills shared by ~2
    own = np.zeros((n_demos, skills), dtype=bool)
    for i in range(n_demos):
        own[i, (3 * i + np.arange(min(OWNED, skills))) % skills] = True
    arrays, _, params = sample_bparhmm(n_demos, rows, 12, skills, ownership=own, seed=7)
    data = make_ar_data(arrays, 1)
    settings = sampler.SamplerSettings(prior=MNIWPrior.from_data(arrays, 1))
    rng = np.random.default_rng(0)
    with threadpool_limits(limits=1):
        # start at the planted skills (not init_state's blocks), so that K is the planted number
        from demoskill.segment.state import ChainState

        state = _true_state(params, arrays, data, ChainState)
        state.stats = _stats(state, data)
        sampler.sweep(state, data, settings, rng)  # warm-up
        visited = []
        start = _cpu()
        for _ in range(args.sweeps):
            sampler.sweep(state, data, settings, rng)
            visited.append(state.n_skills)
        elapsed = _cpu() - start
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    out = {
        "n_demos": n_demos,
        "rows": int(data.Y.shape[0]),
        "skills": skills,
        "skills_mean": float(np.mean(visited)),
        "ms_per_sweep": 1e3 * elapsed / args.sweeps,
        "peak_mib": peak_kib / 1024,
    }
    Path(args.out).write_text(json.dumps(out))
    return 0


def _true_state(params, arrays, data, ChainState):
    """A chain state at the planted skills (ownership, AR parameters; each demo's steps in
    equal blocks of its skills)."""
    K = params.ownership.shape[1]
    N = len(arrays)
    modes = []
    for i in range(N):
        T = int(data.lengths[i])
        owned = np.flatnonzero(params.ownership[i])
        modes.append(owned[(np.arange(T) * owned.size // T)].astype(np.int64))
    return ChainState(
        features=params.ownership.copy(),
        modes=modes,
        A=params.A.copy(),
        Sigma=params.Sigma.copy(),
        eta=[np.ones((K, K)) + 20 * np.eye(K) for _ in range(N)],
        gamma=5.0,
        alpha=1.0,
        kappa=25.0,
        c=1.0,
    )


# -- the parent ----------------------------------------------------------------------------------
def _extract(ref: str) -> Path:
    """The ``src`` folder of ``ref``, extracted once under ``benchmarks/results`` (so that its
    numba cache survives between runs)."""
    commit = git("rev-parse", "--short", ref)
    where = RESULTS / f"baseline-{commit}"
    if not (where / "src").is_dir():
        where.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(
            ["git", "archive", commit, "src"], cwd=ROOT, capture_output=True, check=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", str(where)], input=archive, check=True)
    return where / "src"


def _run(src: Path, argv: list[str]) -> dict:
    env = dict(os.environ, PYTHONPATH=str(src), OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as handle:
        out = handle.name
    try:
        subprocess.run(
            [sys.executable, str(Path(__file__).resolve()), *argv, "--out", out],
            env=env,
            check=True,
        )
        return json.loads(Path(out).read_text())
    finally:
        os.unlink(out)


def _settings(sampler, prior, d: int):
    """The sampler's settings, with the minimum duration only when there is one (a baseline
    from before it takes no such setting)."""
    if d > 1:
        return sampler.SamplerSettings(prior=prior, min_duration=d)
    return sampler.SamplerSettings(prior=prior)


def _trace(sampler, state, data, d: int) -> float:
    return sampler.log_likelihood(state, data, d) if d > 1 else sampler.log_likelihood(state, data)


def save_start_state(path: Path, burn: int, d: int = 1) -> int:
    """Run this version's chain ``burn`` sweeps on mocap6 and save its state."""
    from threadpoolctl import threadpool_limits

    from demoskill.segment import sampler
    from demoskill.segment.ardata import make_ar_data
    from demoskill.segment.mniw import MNIWPrior

    arrays = mocap6_arrays()
    data = make_ar_data(arrays, 1)
    settings = _settings(sampler, MNIWPrior.from_data(arrays, 1), d)
    rng = np.random.default_rng(0)
    with threadpool_limits(limits=1):
        state = sampler.init_state(data, settings, rng)
        for _ in range(burn):
            sampler.sweep(state, data, settings, rng)
    np.savez(
        path,
        values=np.concatenate(arrays),
        lengths=np.array([len(a) for a in arrays]),
        features=state.features,
        modes=np.concatenate(state.modes),
        mode_offsets=np.concatenate([[0], np.cumsum([len(z) for z in state.modes])]),
        A=state.A,
        Sigma=state.Sigma,
        eta=np.stack(state.eta),
        gamma=state.gamma,
        alpha=state.alpha,
        kappa=state.kappa,
        c=state.c,
    )
    return state.n_skills


def _median(values) -> float:
    return float(np.median(values)) if len(values) else float("nan")


def _summarise(results: list[dict]) -> dict:
    moves: dict[str, list[float]] = {}
    for r in results:
        for per_repeat in r["moves_ms"]:
            for k, v in per_repeat.items():
                moves.setdefault(k, []).append(v)
    return {
        "floor": _median([v for r in results for v in r["floor_ms"]]),
        "sweep": _median([v for r in results for v in r["sweep_ms"]]),
        "moves": {k: _median(v) for k, v in moves.items()},
        "skills_end": [v for r in results for v in r["n_skills_end"]],
    }


def print_table(
    base: dict | None, new: dict, base_label: str, sweeps: int, K: int, d: int = 1
) -> None:
    cols = ("baseline", "this") if base else ("this",)
    print(
        f"\nmocap6 (2064 AR steps, D = 12), minimum duration {d} steps, {K} skills at the "
        f"start, {sweeps} sweeps, CPU ms"
    )
    header = f"{'':<32}" + "".join(f"{c:>12}{'share':>7}" for c in cols)
    header += f"{'baseline/this':>15}" if base else ""
    print(header)
    print("-" * len(header))

    def row(label: str, key: str | None, move: str | None = None) -> None:
        cells = ""
        values = []
        for summary in (base, new) if base else (new,):
            if move is not None:
                v = summary["moves"].get(move)
            else:
                v = summary[key]
            values.append(v)
            share = "" if v is None or move is None else f"{100 * v / summary['sweep']:6.1f}%"
            cells += f"{'-' if v is None else f'{v:.3f}':>12}{share:>7}"
        if base:
            a, b = values
            cells += f"{a / b:>15.2f}" if a and b else f"{'':>15}"
        print(f"{label:<32}{cells}")

    row("floor (log-lik + forward passes)", "floor")
    labels = [label for label, _ in MOVES]
    for label in labels:
        if (base and label in base["moves"]) or label in new["moves"]:
            row(f"  {label}", None, label)
    row("sweep (with trace bookkeeping)", "sweep")
    cells = "".join(f"{1e3 / s['sweep']:>12.1f}{'':>7}" for s in ((base, new) if base else (new,)))
    print(f"{'sweeps/s (one core)':<32}{cells}")
    cells = "".join(
        f"{s['sweep'] / s['floor']:>12.2f}{'':>7}" for s in ((base, new) if base else (new,))
    )
    print(f"{'sweep / floor':<32}{cells}")
    if base:
        print(f"baseline: {base_label}")
        if base["moves"].get("log-likelihood trace", 0) > base["moves"].get(
            "log-likelihood matrix", 0
        ):
            print(
                "  (the baseline's trace after every sweep computes the next sweep's likelihood "
                "matrix, which the sweep then reads from the cache: its cost is in the trace row)"
            )


#: Skills each demonstration owns in the scaling runs.
OWNED = 6
SCALING = (
    # (demos, rows per demo, skills): rows x1, x10, x100 at 12 skills ...
    (6, 344, 12),
    (60, 344, 12),
    (600, 344, 12),
    # ... and 6, 12, 24, 48 skills at mocap6's 2064 rows
    (3, 688, 6),
    (12, 172, 24),
    (24, 86, 48),
)


def run_scaling(src: Path, sweeps: int) -> list[dict]:
    rows = []
    for size in SCALING:
        argv = ["--scaling-worker", *map(str, size), "--sweeps", str(sweeps)]
        rows.append(_run(src, argv))
    print("\nscaling (synthetic, D = 12, this version, one core)")
    header = (
        f"{'demos':>6}{'rows':>9}{'skills':>7}{'K mean':>8}{'ms/sweep':>11}{'us/row':>9}"
        f"{'us/row/skill':>14}{'peak MiB':>10}"
    )
    print(header)
    print("-" * len(header))
    for r in rows:
        per_row = 1e3 * r["ms_per_sweep"] / r["rows"]
        print(
            f"{r['n_demos']:>6}{r['rows']:>9}{r['skills']:>7}{r['skills_mean']:>8.1f}"
            f"{r['ms_per_sweep']:>11.2f}{per_row:>9.3f}{per_row / r['skills_mean']:>14.4f}"
            f"{r['peak_mib']:>10.0f}"
        )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default=DEFAULT_BASELINE, help="git ref to compare with")
    parser.add_argument("--no-baseline", action="store_true", help="measure this version only")
    parser.add_argument("--burn", type=int, default=150, help="sweeps to the start state")
    parser.add_argument("--sweeps", type=int, default=100, help="sweeps timed per repeat")
    parser.add_argument("--repeats", type=int, default=2, help="repeats per worker process")
    parser.add_argument("--rounds", type=int, default=2, help="worker processes per version")
    parser.add_argument("--scaling", action="store_true", help="also the rows/skills scaling")
    parser.add_argument("--scaling-sweeps", type=int, default=5)
    parser.add_argument(
        "--min-duration",
        type=int,
        default=1,
        help="minimum run length in AR steps (1: the plain model; 5: the default rule's 0.5 s "
        "at mocap6's 10 Hz; a baseline must have the setting)",
    )
    parser.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--scaling-worker", nargs=3, type=int, dest="size", help=argparse.SUPPRESS)
    parser.add_argument("--state", help=argparse.SUPPRESS)
    parser.add_argument("--out", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        return run_worker(args)
    if args.size:
        return run_scaling_worker(args)

    this_src = ROOT / "src"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        state_file = tmp / "start.npz"
        K = save_start_state(state_file, args.burn, args.min_duration)
        base_src = None
        if not args.no_baseline:
            base_src = _extract(args.baseline)
        worker = ["--worker", "--state", str(state_file), "--sweeps", str(args.sweeps)]
        worker += ["--repeats", str(args.repeats), "--min-duration", str(args.min_duration)]
        base_runs, new_runs = [], []
        for _ in range(args.rounds):
            if base_src is not None:
                base_runs.append(_run(base_src, worker))
            new_runs.append(_run(this_src, worker))
        base = _summarise(base_runs) if base_runs else None
        new = _summarise(new_runs)
        print_table(base, new, args.baseline, args.sweeps, K, args.min_duration)
        scaling = run_scaling(this_src, args.scaling_sweeps) if args.scaling else None
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"bench_sweep-{time.strftime('%Y%m%d-%H%M%S')}.json"
    out.write_text(
        json.dumps(
            {
                "args": {k: v for k, v in vars(args).items() if k not in ("state", "out")},
                "environment": environment(("numpy", "scipy", "numba")),
                "baseline": base,
                "this": new,
                "scaling": scaling,
            },
            indent=1,
        )
    )
    print(f"results written to {out.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
