"""make named-mutants: do the fast core tests catch the wrong implementations issue 13 named?

Issue 13 (point 6) listed eight changes that once passed every core test. Each is applied here,
alone, to a copy of the tree (never the checkout), and the fast core tests run against it; a
change the tests do not fail is a survivor. mutmut (``make mutation``) covers the small
operator and constant changes; these are the physically meaningful ones, some spread over
several lines (a sign in the model and in its Jacobian), which mutmut never makes.

Usage: .venv/bin/python scripts/named_mutants.py [NAME-SUBSTRING ...]
Prints one line per change (caught or SURVIVED, by how many tests, the first few); exit 1 if
any survived.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("config", "daemon", "dbc", "diagnostics", "offline", "plant_emulator", "rig")
TESTS = "tests/daemon/core"


@dataclass(frozen=True)
class NamedMutant:
    name: str
    path: str                              # file inside the tree
    edits: tuple[tuple[str, str], ...]     # (old, new), each old found exactly once


MUTANTS = (
    NamedMutant("differential-torque yaw lever sign (model and Jacobian)",
                "daemon/core/vehicle_model.py",
                (("mz += p.pos_x[i] * fyv - p.pos_y[i] * fxv",
                  "mz += p.pos_x[i] * fyv + p.pos_y[i] * fxv"),
                 ("mz += px * fyv - py * fxv", "mz += px * fyv + py * fxv"),
                 ("d_mz_mu += (px * c + py * s)", "d_mz_mu += (px * c - py * s)"),
                 ("d_mz[j] += px * dfy * c + py * dfy * s",
                  "d_mz[j] += px * dfy * c - py * dfy * s"),
                 ("b_mz[i] = px * b_fy[i] - py * b_fx[i]",
                  "b_mz[i] = px * b_fy[i] + py * b_fx[i]"))),
    NamedMutant("eq. (25) speed and yaw-rate weights swapped", "daemon/core/mpc.py",
                (("self.output_scale = np.tile([math.sqrt(2.0 * t.weight_speed),\n"
                  "                                     math.sqrt(2.0 * t.weight_yaw_rate)], p)",
                  "self.output_scale = np.tile([math.sqrt(2.0 * t.weight_yaw_rate),\n"
                  "                                     math.sqrt(2.0 * t.weight_speed)], p)"),)),
    NamedMutant("eq. (15) rollout cut to one step", "daemon/core/ltr_prediction.py",
                (("for k in range(1, n_predict + 1)", "for k in range(1, 2)"),)),
    NamedMutant("friction ellipse removed from the force bounds", "daemon/core/allocation.py",
                (("else min(1.0, (fy[i] / dy) ** 2 / (margin * margin))", "else 0.0"),)),
    NamedMutant("eq. (18) lag removed", "daemon/core/supervisor.py",
                (("self.speed_lag += dt / (t.tau + dt) * (target - self.speed_lag)",
                  "self.speed_lag = target"),)),
    NamedMutant("eq. (20) wheel-inertia term sign", "daemon/core/estimation/wheel_forces.py",
                (("(torques[i] - m_rr - inertia * omega_dot)",
                  "(torques[i] - m_rr + inertia * omega_dot)"),)),
    NamedMutant("Magic Formula E_y sign", "daemon/core/tyre_model.py",
                (("ey = (c.pey1 + c.pey2 * dfz)", "ey = -(c.pey1 + c.pey2 * dfz)"),)),
    NamedMutant("eq. (4) gravity term sign (model and Jacobian)", "daemon/core/vehicle_model.py",
                (("+ ms * GRAVITY * p.h * math.sin(roll)",
                  "- ms * GRAVITY * p.h * math.sin(roll)"),
                 ("+ ms * GRAVITY * p.h * cos_roll", "- ms * GRAVITY * p.h * cos_roll"))),
)


def copy_tree(target: Path) -> None:
    """The checkout without its venv, git and caches; the packages importable as fwid.*."""
    shutil.copytree(ROOT, target, ignore=shutil.ignore_patterns(
        ".venv", ".git", "reports", "*cache*", "*.egg-info"), symlinks=True)
    (target / "src" / "fwid").mkdir(parents=True)
    for package in PACKAGES:
        (target / "src" / "fwid" / package).symlink_to(Path("..", "..", package))


def mutated(source: str, mutant: NamedMutant) -> str:
    for old, new in mutant.edits:
        if source.count(old) != 1:
            raise SystemExit(f"named-mutants: {mutant.name}: {old!r} is not in {mutant.path} "
                             "exactly once (the code moved: update the edit)")
        source = source.replace(old, new)
    return source


def failed_tests(tree: Path) -> list[str]:
    """The fast core tests that fail in ``tree`` (node ids)."""
    run = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-m", "not hil",
         TESTS], cwd=tree, capture_output=True, text=True,
        env={"PATH": "/usr/bin:/bin", "PYTHONPATH": str(tree / "src")})
    failed = [line.split()[1] for line in run.stdout.splitlines() if line.startswith("FAILED")]
    if run.returncode not in (0, 1) or (run.returncode == 1 and not failed):
        failed.append(f"pytest exit {run.returncode}: {run.stdout.strip().splitlines()[-1:]}")
    return failed


def main(argv: list[str]) -> int:
    chosen = [m for m in MUTANTS if not argv or any(a in m.name for a in argv)]
    survivors = 0
    with tempfile.TemporaryDirectory(prefix="named-mutants-") as tmp:
        tree = Path(tmp) / "tree"
        copy_tree(tree)
        if failed := failed_tests(tree):
            print(f"named-mutants: the unmutated tree fails {failed[:3]}", file=sys.stderr)
            return 2
        for mutant in chosen:
            path = tree / mutant.path
            original = path.read_text()
            path.write_text(mutated(original, mutant))
            start = time.monotonic()
            try:
                failed = failed_tests(tree)
            finally:
                path.write_text(original)
            verdict = f"caught by {len(failed)}" if failed else "SURVIVED"
            survivors += not failed
            names = ", ".join(f.split("::")[-1] for f in failed[:3])
            print(f"{mutant.name:58s} {verdict:13s} {time.monotonic() - start:4.0f} s  {names}",
                  flush=True)
    print(f"named-mutants: {len(chosen) - survivors} of {len(chosen)} caught by {TESTS}")
    return 1 if survivors else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
