"""Two merged sweep folders hold the same results in every field but timings (CI: the Slurm job
array against the unsharded sweep). Reads results.json and savings.json of each."""
import json
import sys
from pathlib import Path

TIMINGS = {"latency_p99_ms", "deadline_misses", "wall_s"}


def rows(folder):
    data = json.loads((Path(folder) / "results.json").read_text())
    return [{k: v for k, v in r.items() if k not in TIMINGS} for r in data]


a, b = sys.argv[1], sys.argv[2]
ra, rb = rows(a), rows(b)
assert len(ra) == len(rb), f"{len(ra)} rows in {a}, {len(rb)} in {b}"
for x, y in zip(ra, rb):
    assert x == y, f"rows differ:\n{x}\n{y}"
sa = json.loads((Path(a) / "savings.json").read_text())
sb = json.loads((Path(b) / "savings.json").read_text())
assert sa == sb, f"savings differ:\n{sa}\n{sb}"
routes = sorted({r["route"] for r in ra})
print(f"{len(ra)} results ({len(routes)} routes) identical but for timings; savings identical:")
for s in sa:
    print(f'  {s["controller"]}: median {s["median_pct"]:.2f} %, p10 {s["p10_pct"]:.2f} %, p90 {s["p90_pct"]:.2f} % over {s["routes"]} routes')
