"""Compile the numba kernels and the batched C kernels into the caches the installed nodes
load, so that a node on a fresh install is ready to publish within seconds (issue 15, item 9).

Without this, the first start of each node JIT-compiles its kernels at import (~15 s on an
idle machine; > 2 min when three nodes compile at once on a loaded 2-core machine), which
ran into the integration tests' and rig_sim's start-up timeouts in a fresh clone.

numba keeps its cache (``cache=True``) in ``__pycache__`` beside each source file, keyed by
that file's path and time stamp: the nodes run the copies colcon installed under
``install/roller_rig/lib/python3.X/site-packages``, so this must import those copies, not
the repository's (run it as ``python scripts/warm_kernels.py`` with the workspace sourced;
the script's own folder, not the repository root, is then first on ``sys.path``). The C
library goes to ``$RIG_NATIVE_CACHE`` (default ``~/.cache/roller_rig``), see
:mod:`rig_sim.core.native`. Called by ``scripts/setup.sh`` after each colcon build; a re-run
with the caches in place only loads them (a few seconds).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path


def main() -> int:
    install = Path(sys.argv[1]).resolve() if len(sys.argv) > 1 else None
    started = time.monotonic()
    # The nodes' kernels: each module compiles (or loads) its kernels when imported, with
    # the argument types the nodes use (rig_sim.core.kernels.warm_up,
    # damper_ctrl.core.kernels.warm_up).
    # Then anything compiled on a node's first steps (the stations the nodes compose, run
    # for a few steps: DirectLoop), and rigctl's fused direct runs and ensembles (numba loop
    # calling the C batch kernels: ensemble).
    import damper_ctrl.core.kernels
    import rig_sim.core.kernels
    from rig_common.resources import config_dir
    from rig_loop import ensemble
    from rig_loop.composition import node_parameters
    from rig_loop.direct import DirectLoop

    modules = (rig_sim.core.kernels, damper_ctrl.core.kernels, ensemble)
    if install is not None:
        for module in modules:
            if install not in Path(module.__file__).resolve().parents:
                print(
                    f"[warm] {module.__name__} imported from {module.__file__}, not from "
                    f"{install}: the nodes would not find this cache",
                    file=sys.stderr,
                )
                return 1
    values = node_parameters(config_dir() / "rig.yaml", mode="lockstep")
    params = {
        node: {k: v for k, v in p.items() if k != "use_sim_time"} for node, p in values.items()
    }
    DirectLoop(params).run(20)
    ensemble.run_direct(DirectLoop(params), 20)
    native = "C batch kernels " + ("built" if ensemble.native.AVAILABLE else "unavailable")
    print(f"[warm] kernels compiled/loaded in {time.monotonic() - started:.1f} s ({native})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
