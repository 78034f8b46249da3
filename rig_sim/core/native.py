"""The batched kernels in C (``batch_kernels.c``): compiled on first use, then loaded so that
numba-compiled code calls them directly.

Why C: the batched RK4 runs sparse matrix-vector products across the runs of a batch in
SIMD lanes. numba cannot be told that the arrays do not alias, so it re-checks and
re-loads per non-zero; the same loop in C with ``restrict`` and explicit 8-run vectors is
~3x faster (measured in docs/performance.md). The arithmetic per run is the single-run
kernels' (:mod:`rig_sim.core.kernels`), operation for operation, with no FMA contraction, so
results stay bit-identical to a run alone; the tests check it.

The shared library is built with the system C compiler (``$CC`` or ``cc``) for this
machine (``-march=native``) into a cache folder (``$RIG_NATIVE_CACHE``, default
``~/.cache/roller_rig``), named by a hash of the source, flags and CPU, so an edit or
another machine gets a fresh build. Without a compiler, or with ``RIG_NATIVE=0``,
:data:`AVAILABLE` is False and ensembles run each member alone (same results, slower).
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import llvmlite.binding as llvm
import numpy as np
from numba import njit, types

from rig_sim.core.kernels import union_csr

SOURCE = Path(__file__).with_name("batch_kernels.c")
FLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-math-errno", "-std=c11",
         "-fPIC", "-shared")  # fmt: skip


def _cpu_key() -> str:
    """The CPU's model and feature flags (``-march=native`` code is only valid on it)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    keys = ("model name", "flags", "Features", "CPU implementer", "CPU part", "CPU variant")
    keep = [line for line in text.splitlines() if line.startswith(keys)]
    return "\n".join(sorted(set(keep)))


def _compiler() -> str | None:
    return shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")


def build(cache_dir: Path | None = None) -> Path:
    """Path of the compiled library, building it if this source, compiler and CPU have no
    build yet. Raises RuntimeError with the compiler's message if it fails."""
    cc = _compiler()
    if cc is None:
        raise RuntimeError("no C compiler found (set CC, or install gcc)")
    folder = Path(cache_dir or os.environ.get("RIG_NATIVE_CACHE")
                  or Path.home() / ".cache" / "roller_rig")  # fmt: skip
    parts = (SOURCE.read_bytes(), " ".join(FLAGS).encode(), cc.encode(), _cpu_key().encode())
    key = hashlib.sha256(b"\0".join(parts)).hexdigest()[:16]
    lib = folder / f"rig_batch_kernels-{key}.so"
    if lib.is_file():
        return lib
    folder.mkdir(parents=True, exist_ok=True)
    # build beside the target and rename: pool workers may build at the same time
    fd, tmp = tempfile.mkstemp(suffix=".so", dir=folder)
    os.close(fd)
    try:
        done = subprocess.run([cc, *FLAGS, str(SOURCE), "-o", tmp, "-lm"], capture_output=True,
                              text=True, check=False)  # fmt: skip
        if done.returncode != 0:
            raise RuntimeError(f"{cc} failed on {SOURCE}:\n{done.stderr.strip()}")
        os.replace(tmp, lib)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return lib


def _load() -> tuple[bool, str]:
    if os.environ.get("RIG_NATIVE", "1") == "0":
        return False, "disabled by RIG_NATIVE=0"
    try:
        llvm.load_library_permanently(str(build()))
    except (RuntimeError, OSError) as error:
        return False, str(error)
    return True, ""


AVAILABLE, WHY_NOT = _load()
if not AVAILABLE and os.environ.get("RIG_NATIVE", "1") != "0":
    print(f"rig_sim.core.native: batched C kernels unavailable ({WHY_NOT}); ensembles run one "
          "run at a time", file=sys.stderr)  # fmt: skip

# The symbols carry the C signature's version: numba's on-disk cache of a function that
# calls them (ensemble._loop) does not see edits to this file or the C file, so a changed
# signature must get a new name (a stale cached caller then fails to link, not corrupt).
_p, _i, _f = types.voidptr, types.int64, types.float64
_rk4 = types.ExternalFunction(
    "rig_rk4_period_runs_v2", types.void(_i, _i, _i, _i, _i, _f, _p, _i, *(_p,) * 10)
)
_sensors = types.ExternalFunction(
    "rig_sensor_values_runs_v2", types.void(_i, _i, _i, _i, *(_p,) * 10)
)


ALIGN = 64  # bytes: a cache line and one 8-run vector (an unaligned one spans two lines)


def pack_operators(per_run: list[tuple[np.ndarray, ...]]) -> tuple[np.ndarray, ...]:
    """The operators of a batch for the C kernels, from each run's matrices in the order of
    :meth:`rig_sim.core.simulator.RigSimulator.operator_matrices`: per slot the union sparsity
    pattern of the runs (:func:`rig_sim.core.kernels.union_csr`) with its rows grouped by number
    of entries k and by whether every run has the same values in the row ("shared": stored
    once, not once per run; bit for bit, so the products are the same), packed into
    (meta (9, 6) int64, ints int64, values float64); meta row = (rows, groups, offsets of
    the (k, rows, shared) triples, the rows and the columns in ints, offset in values).
    Per-run groups come first in a slot and every slot starts on ``ALIGN`` bytes, so their
    vector loads stay aligned for batches of a multiple of 8 runs. Columns stay ascending
    within a row (the sums' order)."""

    lane = ALIGN // 8
    meta, ints, values = [], [], []
    n_int = n_val = 0
    for mats in zip(*per_run, strict=True):
        ptr, idx, val = union_csr(list(mats))
        counts = np.diff(ptr)
        bits = val.view(np.int64)
        same = np.all(bits == bits[:, :1], axis=1)
        shared = np.array([bool(same[ptr[r] : ptr[r + 1]].all()) for r in range(counts.size)])
        rows = np.lexsort((counts, shared))  # per-run rows first, then by k
        keys, n_rows = np.unique(np.column_stack([shared[rows], counts[rows]]), axis=0,
                                 return_counts=True)  # fmt: skip
        groups = np.column_stack([keys[:, 1], n_rows, keys[:, 0]]).ravel()
        entries = [np.arange(ptr[r], ptr[r + 1]) for r in rows]
        vals = [
            val[e, 0] if shared[r] else val[e].ravel() for r, e in zip(rows, entries, strict=True)
        ]
        block = np.concatenate(vals or [[]])
        block = np.concatenate([block, np.zeros(-block.size % lane)])
        meta.append((counts.size, keys.shape[0], n_int, n_int + groups.size,
                     n_int + groups.size + rows.size, n_val))  # fmt: skip
        columns = idx[np.concatenate(entries or [[]]).astype(np.int64)]
        ints += [groups, rows, columns]
        values.append(block)
        n_int += groups.size + rows.size + columns.size
        n_val += block.size
    return (np.array(meta, dtype=np.int64), np.concatenate(ints).astype(np.int64),
            aligned(np.concatenate(values)))  # fmt: skip


def aligned_zeros(shape: int | tuple[int, ...]) -> np.ndarray:
    """A C-contiguous float64 array of zeros starting on an ``ALIGN``-byte boundary. The
    kernels' vector loads are then aligned for batches of a multiple of 8 runs, which
    measured ~18 % faster than numpy's 16-byte-aligned arrays (docs/performance.md)."""
    shape = (shape,) if isinstance(shape, int) else tuple(shape)
    size = int(np.prod(shape)) * 8
    buf = np.zeros(size + ALIGN, dtype=np.uint8)
    start = -buf.ctypes.data % ALIGN
    return buf[start : start + size].view(np.float64).reshape(shape)


def aligned(array: np.ndarray) -> np.ndarray:
    """An aligned float64 copy of ``array`` (see :func:`aligned_zeros`)."""
    out = aligned_zeros(np.shape(array))
    out[...] = array
    return out


def rk4_scratch_size(N: int, nw: int, n: int, K: int, R: int) -> int:
    """Floats of scratch :func:`rk4_period_runs` needs (two stage states, g, cst, zx, the
    weighted sum of the stages, Z)."""
    return R * (2 * (N + 2 * nw) + n + K * N + K * 6 * nw + N + 6 * nw)


def sensor_scratch_size(nw: int, n: int, n_acc: int, R: int) -> int:
    """Floats of scratch :func:`sensor_values_runs` needs (g, zexc, Z, acc_g)."""
    return R * (n + 12 * nw + n_acc)


@njit(cache=True, error_model="numpy")
def rk4_period_runs(xa, F, U, ops, bias, g_hold, scratch, nw, N, S, h, w, nonlinear, ss):
    """:func:`rig_sim.core.kernels.rk4_period` for R runs (C kernel): xa (N + 2nw, R), F (nd, R),
    U (K, 3nw, R), ops from :func:`pack_operators`, g_hold (n, R) receives -D^T F,
    ss[r] = x.x afterwards. All arrays C-contiguous float64; scratch zeroed once."""
    meta, ints, vals = ops
    _rk4(xa.shape[1], nw, N, S, U.shape[0], h, w.ctypes.data, int(nonlinear), meta.ctypes.data,
         ints.ctypes.data, vals.ctypes.data, xa.ctypes.data, F.ctypes.data, U.ctypes.data,
         bias.ctypes.data, g_hold.ctypes.data, scratch.ctypes.data, ss.ctypes.data)  # fmt: skip


@njit(cache=True, error_model="numpy")
def sensor_values_runs(xa, g_hold, u, ops, bias, nw, N, nonlinear, scratch, acc, sr):
    """:func:`rig_sim.core.kernels.sensor_values` for R runs (C kernel): acc (n_acc, R),
    sr (2 nd, R), u (3nw, R); writes g_nl(x) into rows N.. of xa, as the scalar kernel."""
    meta, ints, vals = ops
    _sensors(xa.shape[1], nw, N, int(nonlinear), meta.ctypes.data, ints.ctypes.data,
             vals.ctypes.data, xa.ctypes.data, g_hold.ctypes.data, u.ctypes.data,
             bias.ctypes.data, scratch.ctypes.data, acc.ctypes.data, sr.ctypes.data)  # fmt: skip
