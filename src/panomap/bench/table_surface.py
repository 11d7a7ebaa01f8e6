"""Table IV under protocol ``surface`` (panomap.eval.surface): precision against the city's exact
mesh, recall of its hit points, at 5, 10 and 20 cm, for the same methods as Table IV. The paper
has no such numbers, so the table has no paper column."""

from __future__ import annotations

from panomap.bench.tables import Table, _best, _get, _missing, _pct

COLUMNS = ["method", "P@0.05 (%)", "R@0.05 (%)", "F@0.05 (%)", "P@0.1 (%)", "R@0.1 (%)",
           "F@0.1 (%)", "F@0.2 (%)", "time (s)"]


def table_surface(results: dict[str, dict], exps) -> Table:
    t = Table("IV-surface", "Table IV: reconstruction under protocol surface (precision vs "
              "the exact GT mesh, recall of the GT hit points)", list(COLUMNS))
    for e in (e for e in exps if e.key in ("tsdf", "siren") or e.key.startswith("preset_")):
        r = results.get(e.key) or {}
        bt = _get(r, "surface", "by_threshold") or {}
        t.rows.append([e.labels["method"]] + [
            _pct(_get(bt, th, k)) for th, k in (
                ("0.05", "precision"), ("0.05", "recall"), ("0.05", "fscore"),
                ("0.1", "precision"), ("0.1", "recall"), ("0.1", "fscore"), ("0.2", "fscore"))
        ] + [r.get("time_s")])
    col = COLUMNS.index("F@0.05 (%)")
    missing, best = _missing(t.rows, col), _best(t.rows, col, lower=False)
    if missing:
        t.verdict = missing + "."
    elif best is not None:
        t.verdict = f"the best F@0.05 against the true surface is {t.rows[best][0]}'s."
    return t
