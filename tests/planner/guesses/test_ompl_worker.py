"""The OMPL worker process: started from a script without a main guard."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]


def test_a_script_without_a_main_guard_runs_once_and_gets_its_reply(tmp_path) -> None:
    """multiprocessing would import the parent's main script in the forkserver child: a
    script without ``if __name__ == "__main__":`` would run again there and the parent would
    see a broken pipe. The worker runs ``dict(job)`` (a builtin, nothing from the script)."""
    script = tmp_path / "user_script.py"
    runs = tmp_path / "runs.txt"
    script.write_text(textwrap.dedent(f"""
        from planner.guesses.ompl_worker import run_seeded
        with open({str(runs)!r}, "a") as f:
            f.write("ran\\n")
        reply = run_seeded(dict, {{"seed": 4, "x": [1, 2]}}, 60.0,
                           preload=["planner.guesses.ompl_worker"], error=RuntimeError,
                           name="plain")
        print("reply", reply)
    """))
    done = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": str(REPO)})
    assert done.returncode == 0, done.stderr
    assert "reply {'seed': 4, 'x': [1, 2]}" in done.stdout
    assert runs.read_text() == "ran\n"
