"""What the cluster path costs over local processes: the quickstart suite on a 2-node Ray
cluster on this machine (1 CPU per node) against ``compare --jobs 2`` on the same machine.

Both arms run every cell of the suite with the same two CPUs; the cluster arm also ships each
cell's store to the driver at every checkpoint. The cluster is started once, before timing
(as ``ray start`` would be), and the arms alternate (local, cluster, cluster, local, ...) so a
slow spell of the machine falls on both. Printed: cells per hour of each arm and their ratio
(cluster / local; 1.0 means the cluster path costs nothing), and whether every cluster store
equals its local twin (the digest of tests/test_behaviour_hashes.py).

    python benchmarks/suite_cluster.py            # the quickstart suite as shipped (~10-15 min)
    python benchmarks/suite_cluster.py --quick    # 1 seed, 60 k steps per cell (~2 min)
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SUITE = ROOT / "configs" / "suites" / "quickstart.yaml"


def _suite(tmp: Path, quick: bool) -> tuple[Path, dict[str, object]]:
    """The suite file to run and the overrides of every cell (--quick: one seed, small)."""
    if not quick:
        return SUITE, {}
    import yaml

    data = yaml.safe_load(SUITE.read_text())
    data["seeds"] = data["seeds"][:1]
    data["base"] = str((SUITE.parent / data["base"]).resolve())
    path = tmp / "quickstart_quick.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path, {"budget.steps": 60000}


def _arm(kind: str, suite: Path, over: dict[str, object], out: Path, address: str) -> float:
    """Wall seconds of one run of the whole suite into a fresh ``out``."""
    from gesp_evo.experiment.cluster import ClusterOptions
    from gesp_evo.experiment.suite import run_suite

    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    if kind == "local":
        run_suite(suite, out, jobs=2, overrides=over, progress=False)
    else:
        run_suite(suite, out, overrides=over, progress=False, cluster=ClusterOptions(address))
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one seed, 60 k steps per cell")
    ap.add_argument("--rounds", type=int, default=1, help="rounds of both arms (alternating)")
    args = ap.parse_args()

    import ray
    from ray.cluster_utils import Cluster

    sys.path.insert(0, str(ROOT))
    from tests.test_behaviour_hashes import store_digest

    with tempfile.TemporaryDirectory(prefix="suite-cluster-") as tmpdir:
        tmp = Path(tmpdir)
        suite, over = _suite(tmp, args.quick)
        cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 1})
        cluster.add_node(num_cpus=1)
        cluster.wait_for_nodes()
        try:
            seconds: dict[str, list[float]] = {"local": [], "cluster": []}
            for r in range(args.rounds):
                order = ("local", "cluster") if r % 2 == 0 else ("cluster", "local")
                for kind in order:
                    seconds[kind].append(_arm(kind, suite, over, tmp / kind, cluster.address))
                    print(f"round {r + 1} {kind}: {seconds[kind][-1]:.1f} s", flush=True)
            cells = sorted(p.name for p in (tmp / "local").iterdir())
            same = all(store_digest(tmp / "local" / c / "run.db")
                       == store_digest(tmp / "cluster" / c / "run.db") for c in cells)
        finally:
            ray.shutdown()
            cluster.shutdown()
    per_hour = {k: len(cells) * 3600 / min(v) for k, v in seconds.items()}
    print(f"\n{SUITE.name}{' --quick' if args.quick else ''}: {len(cells)} cells, "
          f"fastest of {args.rounds} round(s)")
    print("| arm                        | wall s | cells/hour |")
    print("|----------------------------|--------|------------|")
    print(f"| compare --jobs 2 (local)   | {min(seconds['local']):6.1f} | "
          f"{per_hour['local']:10.1f} |")
    print(f"| compare --ray (2 nodes x 1)| {min(seconds['cluster']):6.1f} | "
          f"{per_hour['cluster']:10.1f} |")
    print(f"ratio cluster / local: {per_hour['cluster'] / per_hour['local']:.3f}; "
          f"stores equal: {same}")


if __name__ == "__main__":
    main()
