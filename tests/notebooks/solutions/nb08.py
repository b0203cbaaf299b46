"""Reference solutions of notebook 08's exercises (read by ``sparsepose_lite.exercises``)."""

from sparsepose_lite.figures import timing_rows


def quick_minus_full(runs):
    """Exercise 1: per shared C, the quick protocol's RRA@15 (%) minus the full one's."""
    res = {k: runs[k]["summary"]["results"]["sparsepose"] for k in ("quick", "full")}
    shared = sorted(set(res["quick"]) & set(res["full"]), key=int)
    return {
        int(C): 100 * (res["quick"][C]["mean"]["rra@15"] - res["full"][C]["mean"]["rra@15"])
        for C in shared
    }


def speedup(rows):
    """Exercise 2: COLMAP's seconds per sequence over sparsepose's, at C = 3 and 9."""
    out = {}
    for C in (3, 9):
        _, table = timing_rows(rows, views=C)
        by = {r["method"]: r["seconds"] for r in table}
        out[C] = by["colmap"] / by["sparsepose"]
    return out


def refinement_gain(rows):
    """Exercise 3: per method, the mean RRA@15 gain (points) of the refined cameras at C = 9."""
    gains = {}
    for r in rows:
        if r["views"] == 9:
            gains.setdefault(r["method"], []).append(100 * (r["rra@15_refined"] - r["rra@15"]))
    return {m: sum(v) / len(v) for m, v in gains.items()}
