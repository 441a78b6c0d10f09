"""Process start to exit of ``paradapt run --no-plots --quiet`` (default 20 s Kamal-ol-molk
scenario) and of ``paradapt --version`` (the interpreter and CLI alone), as subprocesses.

Reports wall and CPU (user + system) seconds of the child: on a loaded machine the wall
time includes waiting for a CPU, the CPU time does not. Also lists which heavy modules
the ``--no-plots`` run imported (none of matplotlib, cv2, numba should be there).
"""

from __future__ import annotations

import os
import resource
import subprocess
import sys
import tempfile
import time

TOP_LEVEL = False

_PROBE = ("import runpy, sys; sys.argv = ['paradapt'] + sys.argv[1:]; "
          "import atexit; atexit.register(lambda: print('MODULES', ','.join(sorted(m for m in "
          "sys.modules if m.split('.')[0] in ('matplotlib', 'cv2', 'numba', 'scipy', 'ray', "
          "'optuna'))), file=sys.stderr)); "
          "from paradapt.cli import main; sys.exit(main())")


def _child(args: list[str]) -> tuple[float, float, str]:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    res = subprocess.run([sys.executable, "-c", _PROBE, *args], capture_output=True, text=True,
                         check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    mods = next((ln.split(" ", 1)[1] if " " in ln else "" for ln in res.stderr.splitlines()
                 if ln.startswith("MODULES")), "")
    return wall, cpu, mods


def run(quick: bool = False) -> dict[str, object]:
    from benchmarks._reference import pure_python_reference_s

    reps = 1 if quick else 3
    with tempfile.TemporaryDirectory() as tmp:
        runs = [_child(["run", "--no-plots", "--quiet", "--out", os.path.join(tmp, f"r{i}")])
                for i in range(reps)]
        bare = [_child(["--version"]) for _ in range(reps)]
    best = min(runs)
    return {
        "run_no_plots_wall_s": best[0],
        "run_no_plots_cpu_s": min(r[1] for r in runs),
        "version_wall_s": min(b[0] for b in bare),
        "version_cpu_s": min(b[1] for b in bare),
        "heavy_modules_imported": best[2],
        # with it set (as in some sandboxes) every process compiles paradapt's modules
        # anew (~0.1-0.2 s here); a normal install has them compiled
        "python_dont_write_bytecode": bool(os.environ.get("PYTHONDONTWRITEBYTECODE")),
        "pure_python_reference_s": pure_python_reference_s(),
    }
