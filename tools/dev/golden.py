"""Behaviour check through the command line: record numbers once, check them after a change.

    python tools/dev/golden.py record docs/data/golden.json   # before a refactor
    python tools/dev/golden.py check docs/data/golden.json    # after it: every number must be the same

What it runs (every command seeded, on the CPU): a tiny GPG training run (every metrics.jsonl row and the held-out
summary), flights of the shipped policy, go-to-goal and that tiny run through `swarm-sim fly --json`, and a tiny
`swarm-sim eval` matrix with GPG, VPG and PPO (every run's per-update rewards and held-out numbers, the reference
controllers and every transfer flight at full precision). Wall times and paths are dropped. Integers, strings and
booleans are compared exactly; floats to float32 rounding (FLOAT_RTOL, FLOAT_ATOL), and numbers `fly --json` prints
rounded to one unit of their last printed digit (PRINTED_ATOL). XLA's CPU code rounds the last bits differently on
different CPU models: on the AMD EPYC of 2026-12-18 the losses and rewards differed from the record by 1e-7 relative,
with every count and success the same. On one machine the numbers are identical run after run.
tests/integration/test_reproducible.py checks the training run and its flight in the test suite.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]  # tools/dev/ -> the repository
TRAIN = ["--robots", "3", "--worlds", "8", "--horizon", "20", "--updates", "3", "--eval-every", "1", "--eval-episodes", "4"]
TRAIN += ["--hidden", "8"]
FLIGHTS = [
    ["--robots", "11", "--formation", "arrowhead", "--seed", "1", "--policy", "policies/gcn_3robots.msgpack"],
    ["--robots", "11", "--formation", "swap", "--controller", "goto"],
    ["--robots", "7", "--formation", "circle", "--start", "line", "--duration", "8", "--policy", "policies/gcn_3robots.msgpack"],
]
EVAL = ["--quick", "--seeds", "0", "--robots-train", "3", "--updates", "2", "--worlds", "4", "--horizon", "20"]
EVAL += ["--eval-every", "1", "--eval-episodes", "4", "--hops", "1,2", "--graph-robots", "3", "--fig8-robots", "3"]
EVAL += ["--fig8-hops", "2", "--transfer-robots", "11", "--formations", "arrowhead,swap", "--starts", "random"]
EVAL += ["--no-progress", "--compile-cache", "none"]
DROP = {"time_s", "wall_s", "policy", "recording", "dir", "policy_run", "machine"}


def cli(*args: str) -> str:
    proc = subprocess.run(
        [sys.executable, "-m", "swarm_sim.cli", *args], cwd=ROOT, capture_output=True, text=True, env=dict(os.environ)
    )
    if proc.returncode != 0:
        raise SystemExit(f"swarm-sim {' '.join(args)} failed:\n{proc.stderr[-2000:]}")
    return proc.stdout


def scrub(obj):
    if isinstance(obj, dict):
        return {k: scrub(v) for k, v in obj.items() if k not in DROP}
    if isinstance(obj, list):
        return [scrub(v) for v in obj]
    return obj


def training_and_flights(tmp: Path) -> dict:
    """The fast part (about a minute): a tiny training run and four flights."""
    run = tmp / "run"
    cli("train", *TRAIN, "--out", str(run), "--no-record")
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    summary = json.loads((run / "summary.json").read_text())
    flights = [json.loads(cli("fly", *f, "--json")) for f in FLIGHTS]
    flights.append(
        json.loads(cli("fly", "--robots", "5", "--formation", "line", "--policy", str(run), "--json", "--duration", "4"))
    )
    return scrub({"train_rows": rows, "train_summary": summary, "flights": flights})


def evaluation(tmp: Path) -> dict:
    out = tmp / "results"
    cli("eval", *EVAL, "--out", str(out))
    res = json.loads((out / "results.json").read_text())
    runs = [
        {k: r[k] for k in ("id", "rewards", "held_out_reward", "held_out_success", "held_out_collisions")} for r in res["runs"]
    ]
    return scrub({"eval_runs": runs, "eval_references": res["references"], "eval_flights": res["flights"]})


def collect(fast_only: bool = False) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        data = training_and_flights(Path(tmp))
        if not fast_only:
            data.update(evaluation(Path(tmp)))
    return data


ROUNDED_SINCE_RECORDED = {"mean_dist_m": 4}
"""`fly --json` prints these keys rounded to this many decimals (issue 14; like the other distances); a record made
before holds them at full precision, so the check rounds the recorded value the same way: the rest is exact."""


RENAMED_SINCE_RECORDED = {"controller": {"gcn": "learned"}}
"""`fly --json` prints these strings under a new name (issue 24: the learned controller is `learned`, `gcn` before);
a record made before holds the old name, so the check reads it as the new one: the rest is exact."""


FLOAT_RTOL = 1e-5
"""Relative difference two floats may have: about 100 float32 ulps, far below what any change of behaviour moves."""
FLOAT_ATOL = 1e-5
"""Absolute difference any float may have: long flights amplify last-bit differences (on 2026-12-18 a 6 mm minimum
separation of a tiny eval's transfer flight came out 4 um from the record)."""
PRINTED_ATOL = 1.5e-4
"""Absolute difference allowed for floats of the flights, which `fly --json` prints to 4 decimals: one unit of the last
digit, where a last-bit difference rounds the other way."""


def printed(path: str) -> bool:
    """A number of the `fly --json` flights, which it prints rounded."""
    return path.startswith(".flights")


def same_number(want: float, got: float, path: str) -> bool:
    atol = PRINTED_ATOL if printed(path) else FLOAT_ATOL
    return math.isclose(want, got, rel_tol=FLOAT_RTOL, abs_tol=atol)


def diff(want, got, path: str = "") -> list[str]:
    key = path.rsplit(".", 1)[-1]
    if printed(path) and key in ROUNDED_SINCE_RECORDED and isinstance(want, float):
        want = round(want, ROUNDED_SINCE_RECORDED[key])
    if printed(path) and key in RENAMED_SINCE_RECORDED and isinstance(want, str):
        want = RENAMED_SINCE_RECORDED[key].get(want, want)
    if isinstance(want, dict) and isinstance(got, dict):
        out = [f"{path}.{k}: missing" for k in want if k not in got]
        return out + [d for k in want if k in got for d in diff(want[k], got[k], f"{path}.{k}")]
    if isinstance(want, list) and isinstance(got, list):
        if len(want) != len(got):
            return [f"{path}: {len(want)} items recorded, {len(got)} now"]
        return [d for i, (a, b) in enumerate(zip(want, got, strict=True)) for d in diff(a, b, f"{path}[{i}]")]
    floats = isinstance(want, float) and isinstance(got, float)
    return [] if want == got or (floats and same_number(want, got, path)) else [f"{path}: recorded {want!r}, now {got!r}"]


def main() -> int:
    if len(sys.argv) != 3 or sys.argv[1] not in ("record", "check"):
        print(__doc__.strip().splitlines()[0], "\nusage: python tools/dev/golden.py record|check FILE", file=sys.stderr)
        return 2
    mode, path = sys.argv[1], Path(sys.argv[2])
    got = collect()
    if mode == "record":
        path.write_text(json.dumps(got, indent=1) + "\n")
        print(f"recorded {path}")
        return 0
    problems = diff(json.loads(path.read_text()), got)
    for p in problems[:40]:
        print(p)
    print("as recorded" if not problems else f"{len(problems)} differences")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
