"""The limits of docs/reliability.md: each refuses with one line naming its environment
variable, and raising the variable lets the same input through."""

from __future__ import annotations

import io
import subprocess
import sys
import textwrap
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest

from demoskill import limits
from demoskill._archive import ArchiveError, load_arrays
from demoskill.cli import main
from demoskill.exceptions import DemoskillError, SegmentationError
from demoskill.io import load_demonstration
from demoskill.io.table import read_whitespace_table
from demoskill.segment.estimator import BPARHMM


def zeros_npz(path: Path, n_values: int) -> Path:
    """A demonstration archive whose ``values`` are ``n_values`` zeros, deflated: a "zip
    bomb" of 8 bytes per value unpacked for about 1/1000 of that on disk."""
    n_rows = n_values // 2
    buffer = io.BytesIO()
    np.savez_compressed(buffer, times=np.arange(n_rows, dtype=float), values=np.zeros((n_rows, 2)))
    path.write_bytes(buffer.getvalue())
    return path


def test_an_archive_over_the_limit_is_refused_before_unpacking(tmp_path, monkeypatch, capsys):
    bomb = zeros_npz(tmp_path / "bomb.npz", 1 << 20)  # 8 MiB of values, 4 MiB of times
    assert bomb.stat().st_size < 0.1 * (12 << 20)
    monkeypatch.setenv(limits.ARCHIVE_BYTES_VARIABLE, str(4 << 20))
    assert main(["info", str(bomb)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and str(bomb) in err and limits.ARCHIVE_BYTES_VARIABLE in err
    assert "unpacks to 12.6 MB (by its directory)" in err  # 12 MiB and two .npy headers
    monkeypatch.setenv(limits.ARCHIVE_BYTES_VARIABLE, str(16 << 20))
    assert load_demonstration(bomb).n_steps == 1 << 19


def test_an_array_header_claiming_more_than_its_member_is_refused(tmp_path) -> None:
    """A member whose .npy header claims 8 GB of data (its directory says a few bytes)."""
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (10**9,)}
    )
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("values.npy", b"\x93NUMPY\x01\x00" + header.getvalue()[8:] + b"\0" * 64)
    with pytest.raises(ArchiveError, match="by its header"):
        load_arrays(io.BytesIO(buffer.getvalue()))
    with pytest.raises(ArchiveError, match="damaged: its header claims 8 GB"):
        load_arrays(io.BytesIO(buffer.getvalue()), limit=10**10)


#: Source of ``peak_kb()`` for a child process: its own peak resident memory. Linux keeps
#: ``ru_maxrss`` across fork and exec, so a child of a large test process would report the
#: parent's peak (seen: 642 MB for a 170 MB child of a pytest worker); ``VmHWM`` belongs to the
#: child's own address space.
PEAK_KB = textwrap.dedent(
    """
    def peak_kb():
        import resource
        try:
            with open("/proc/self/status") as status:
                for line in status:
                    if line.startswith("VmHWM:"):
                        return int(line.split()[1])
        except OSError:
            pass
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    """
)


@pytest.mark.slow
def test_a_3_gb_deflate_bomb_takes_no_memory_in_info(tmp_path) -> None:
    """The issue's case: 3 GB of zeros in a ~3 MB archive; ``demoskill info`` in a fresh
    process refuses it with its peak memory far below the unpacked size."""
    bomb = tmp_path / "bomb.npz"
    n_rows = 3 * 10**9 // 16
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(
        header, {"descr": "<f8", "fortran_order": False, "shape": (n_rows, 2)}
    )
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive:
        with archive.open("values.npy", "w", force_zip64=True) as member:
            member.write(header.getvalue())
            chunk = bytes(1 << 24)
            for _ in range(n_rows * 16 // len(chunk)):
                member.write(chunk)
            member.write(bytes(n_rows * 16 % len(chunk)))
        archive.writestr("times.npy", b"")
    assert bomb.stat().st_size < 5_000_000
    code = (
        textwrap.dedent(
            f"""
        from demoskill.cli import main
        status = main(["info", {str(bomb)!r}])
        """
        )
        + PEAK_KB
        + "print(status, peak_kb())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    status, max_rss_kb = map(int, out.stdout.split())
    assert status == 2 and "DEMOSKILL_MAX_ARCHIVE_BYTES" in out.stderr
    assert max_rss_kb < 500_000, max_rss_kb  # the process, not 12 GB


def test_more_channels_than_rows_fails_before_sampling(tmp_path, capsys, monkeypatch) -> None:
    """A 50-row file with 10,000 columns: one line at once (the check runs before any
    sampling; the sampler is replaced by one that fails the test)."""
    path = tmp_path / "wide.txt"
    rng = np.random.default_rng(1)
    np.savetxt(path, rng.standard_normal((50, 10_000)), fmt="%.3f")

    def no_sampling(*args, **kwargs):
        raise AssertionError("the sampler ran")

    monkeypatch.setattr("demoskill.segment.estimator.run_chains", no_sampling)
    assert main(["segment", str(path), "--chains", "1", "--iters", "1", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert "49 AR steps for 10000 channels" in err and limits.REGRESSORS_VARIABLE in err


def test_the_channels_limit_can_be_raised(monkeypatch) -> None:
    rng = np.random.default_rng(2)
    data = [rng.standard_normal((30, 40))]  # 29 steps, 40 regressors (AR(1))
    with pytest.raises(SegmentationError, match="29 AR steps for 40 channels"):
        BPARHMM(n_chains=1, n_iter=1, random_state=0, n_jobs=1).fit(data)
    monkeypatch.setenv(limits.REGRESSORS_VARIABLE, "2")
    model = BPARHMM(n_chains=1, n_iter=1, random_state=0, n_jobs=1).fit(data)
    assert model.segmentation_.demos[0].labels.shape == (30,)


def test_worker_count_is_capped_at_the_cpus_unless_raised(monkeypatch) -> None:
    cpus = limits.available_cpus()
    assert BPARHMM(n_chains=1000, n_jobs=1000)._workers() == cpus
    assert BPARHMM(n_chains=2, n_jobs=1000)._workers() == min(2, cpus)  # one per chain
    monkeypatch.setenv(limits.JOBS_VARIABLE, str(cpus + 3))
    assert BPARHMM(n_chains=1000, n_jobs=1000)._workers() == cpus + 3
    assert BPARHMM(n_chains=1000)._workers() == cpus  # the default is still the CPUs
    assert limits.worker_count(None, 2) == min(2, cpus + 3) and limits.worker_count(1) == 1
    monkeypatch.setenv(limits.JOBS_VARIABLE, "lots")
    with pytest.raises(DemoskillError, match="DEMOSKILL_MAX_JOBS='lots': expected a positive"):
        limits.max_jobs()


def test_a_text_table_is_read_in_memory_proportional_to_its_numbers(tmp_path) -> None:
    """50,000 rows x 3 columns (2 MB of text): the peak of Python allocations while
    reading stays within 3x the 8 bytes kept per number and per row (array growth copies at
    most once), where reading the text whole costs several times the file."""
    n_rows, n_cols = 50_000, 3
    path = tmp_path / "long.txt"
    rng = np.random.default_rng(3)
    np.savetxt(path, rng.standard_normal((n_rows, n_cols)), fmt="%.10f")
    kept = 8 * n_rows * (n_cols + 1)
    tracemalloc.start()
    try:
        table = read_whitespace_table(path)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert table.data.shape == (n_rows, n_cols)
    np.testing.assert_allclose(table.data[-1], np.loadtxt(path, skiprows=n_rows - 1), atol=1e-10)
    assert path.stat().st_size > 1.2 * kept
    assert peak < 3 * kept + 1_000_000, (peak, kept)


@pytest.mark.slow
def test_a_2_million_row_text_file_in_a_fresh_process(tmp_path) -> None:
    """The issue's case: 2,000,000 rows (the issue measured 2.8 GB for 243 MB of text)."""
    n_rows, n_cols = 2_000_000, 8
    path = tmp_path / "long.txt"
    with open(path, "w") as handle:
        row = " ".join(["0.1234567890"] * n_cols) + "\n"
        for _ in range(n_rows // 1000):
            handle.write(row * 1000)
    code = (
        textwrap.dedent(
            f"""
        from demoskill.io import load_demonstration
        demo = load_demonstration({str(path)!r})
        """
        )
        + PEAK_KB
        + "print(demo.n_steps, peak_kb())\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=900)
    n_steps, max_rss_kb = map(int, out.stdout.split())
    assert n_steps == n_rows, out.stderr
    kept_kb = 8 * n_rows * (n_cols + 2) // 1000  # values, line numbers, times
    assert max_rss_kb < 4 * kept_kb + 300_000, (max_rss_kb, kept_kb)
