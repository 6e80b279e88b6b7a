"""Failures with their reasons, and the versions and input hashes the seeds recorded in metrics.json."""

from __future__ import annotations

from collections import Counter, defaultdict

from flow.report.seeds import SeedView

MISSING_REASON = "no metrics.json: not run yet, still running, or interrupted"


def failures(seeds: list[SeedView]) -> list[dict]:
    """Every seed that did not finish ok: its stage, reason and the end of its run.log."""
    out = []
    for s in seeds:
        if s.status == "ok":
            continue
        done = [st.name for st in s.stages]
        out.append({"design": s.design, "method": s.method, "seed": s.seed, "status": s.status,
                    "stage": s.metrics.get("stage") or (f"after {done[-1]}" if done else "-"),
                    "error": s.metrics.get("error", ""),
                    "reason": MISSING_REASON if s.status == "missing" else (s.metrics.get("reason") or "-"),
                    "log": s.log_tail(), "folder": str(s.folder)})
    return out


def versions(seeds: list[SeedView]) -> list[dict]:
    """One row per (package, version) with the number of seeds that ran with it."""
    count: dict[str, Counter] = defaultdict(Counter)
    for s in seeds:
        for k, v in (s.metrics.get("versions") or {}).items():
            count[k][str(v)] += 1
    total = sum(1 for s in seeds if s.metrics.get("versions"))
    return [{"key": k, "value": v, "seeds": n, "total": total, "differs": len(c) > 1}
            for k, c in sorted(count.items()) for v, n in c.most_common()]


def input_hashes(seeds: list[SeedView]) -> list[dict]:
    """One row per (design, input file, sha256): the design files and method inputs (checkpoints) hashed."""
    count: dict[tuple[str, str], Counter] = defaultdict(Counter)
    users: dict[tuple[str, str, str], set] = defaultdict(set)
    totals: Counter = Counter()
    for s in seeds:
        hashes = s.metrics.get("input_hashes") or {}
        totals[s.design] += bool(hashes)
        for k, v in hashes.items():
            count[(s.design, k)][v] += 1
            users[(s.design, k, v)].add(s.method)
    return [{"design": d, "key": k, "sha256": h, "seeds": n, "total": totals[d], "differs": len(c) > 1,
             "methods": "all" if k.startswith("design.") else ", ".join(sorted(users[(d, k, h)]))}
            for (d, k), c in sorted(count.items()) for h, n in c.most_common()]
