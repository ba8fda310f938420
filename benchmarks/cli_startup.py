"""Start-up benchmark of the command line: wall clock of the commands that should answer
at once.

Run: ``python -m benchmarks.cli_startup [--runs 10] [--core 0] [--scene scenes/octarm.yaml]``.
Times ``tentacle --help``, ``tentacle schema`` and ``tentacle check SCENE`` (a scene of
primitives), each as ``--runs`` fresh processes (``python -m planner ...``) pinned to one
core with ``taskset -c CORE`` when ``taskset`` exists, and prints a small table of the
median, minimum and maximum wall clock [s] and whether CasADi was imported. The target of
issue 23 is a median of at most 0.5 s each. Not a test: numbers are printed, never
asserted (``tests/planner/cli/test_cli.py`` asserts what is imported).
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The commands timed, by label: the arguments after ``tentacle``.
COMMANDS = {
    "--help": ["--help"],
    "schema": ["schema"],
    "check": ["check", "{scene}"],
}

#: Run in the child to learn which heavy modules one command imports (not timed).
_PROBE = ("import sys, io, contextlib, planner.cli.main as m\n"
          "with contextlib.redirect_stdout(io.StringIO()):\n"
          "    try:\n"
          "        m.main(sys.argv[1:], out=io.StringIO(), err=io.StringIO())\n"
          "    except SystemExit:\n"
          "        pass\n"
          "heavy = ('casadi', 'ompl', 'fcl', 'trimesh', 'scipy', 'matplotlib')\n"
          "print(','.join(h for h in heavy if h in sys.modules))\n")


def _prefix(core: int | None) -> list[str]:
    """``taskset -c CORE`` when a core is asked for and ``taskset`` exists, else nothing."""
    if core is None or shutil.which("taskset") is None:
        return []
    return ["taskset", "-c", str(core)]


def time_command(argv: list[str], runs: int, core: int | None) -> list[float]:
    """Wall clock [s] of ``runs`` fresh ``python -m planner argv`` processes."""
    cmd = [*_prefix(core), sys.executable, "-m", "planner", *argv]
    times = []
    for _ in range(runs):
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True)
        times.append(time.perf_counter() - t0)
        if proc.returncode != 0:
            raise RuntimeError(f"{' '.join(argv)} exited {proc.returncode}: "
                               f"{proc.stderr.decode(errors='replace')[-500:]}")
    return times


def heavy_imports(argv: list[str]) -> str:
    """The heavy modules (CasADi, OMPL, FCL, ...) one run of ``argv`` imports, or ``-``."""
    proc = subprocess.run([sys.executable, "-c", _PROBE, *argv], cwd=ROOT,
                          capture_output=True, text=True, check=True)
    return proc.stdout.strip() or "-"


def main(argv: list[str] | None = None) -> int:
    """Time every command and print the table; returns the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10, help="fresh processes per command")
    parser.add_argument("--core", type=int, default=0,
                        help="pin to this core (taskset); -1 for no pinning")
    parser.add_argument("--scene", default="scenes/octarm.yaml",
                        help="scene of primitives for check")
    args = parser.parse_args(argv)
    core = None if args.core < 0 else args.core
    pin = " ".join(_prefix(core)) or "not pinned"
    print(f"CLI start-up, median of {args.runs} fresh processes ({pin}), python "
          f"{sys.version.split()[0]}")
    print(f"{'command':<10} {'median s':>9} {'min s':>7} {'max s':>7}  heavy imports")
    for label, template in COMMANDS.items():
        cmd = [a.format(scene=args.scene) for a in template]
        times = time_command(cmd, args.runs, core)
        print(f"{label:<10} {statistics.median(times):9.3f} {min(times):7.3f} "
              f"{max(times):7.3f}  {heavy_imports(cmd)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
