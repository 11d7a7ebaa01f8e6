"""Rich tables of evaluation results: one method, or several side by side."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.2f}"


def _num(x, fmt: str = "{:.4f}") -> str:
    return "-" if x is None else fmt.format(x)


def _mb(b) -> str:
    return "-" if b is None else f"{b / 1e6:.2f}"


def summary_row(m: dict) -> dict[str, str]:
    """The headline numbers of one method's metrics dict as strings."""
    p = m.get("paper") or {}
    sem = m.get("semantic") or {}
    mem = m.get("memory") or {}
    return {
        "CD (m^2)": _num(p.get("chamfer_sq_m2")),
        "CD-L1 (m)": _num(p.get("chamfer_l1_m")),
        "P (%)": _pct(p.get("precision")),
        "R (%)": _pct(p.get("recall")),
        "F (%)": _pct(p.get("fscore")),
        "mIoU (%)": _pct(sem.get("miou")),
        "mIoU-17 (%)": _pct(sem.get("miou_paper17")),
        "map (MB)": _mb(mem.get("map_bytes")),
        "time (s)": _num(m.get("time_s"), "{:.0f}"),
    }


def comparison_table(results: dict[str, dict], title: str) -> Table:
    """Methods as rows, the paper protocol's numbers as columns."""
    rows = {name: summary_row(m) for name, m in results.items()}
    first = next(iter(results.values()))
    table = Table(title=f"{title} (paper protocol, threshold {first.get('threshold_m', 0.5):g} m)")
    table.add_column("method")
    for col in next(iter(rows.values())):
        table.add_column(col, justify="right")
    for name, row in rows.items():
        table.add_row(name, *row.values())
    return table


def prbonn_table(results: dict[str, dict]) -> Table:
    """The PRBonn protocol row(s): accuracy, completeness, Chamfer and P/R/F per threshold."""
    first = next((m["prbonn"] for m in results.values() if m.get("prbonn")), {})
    voxel, trunc = first.get("down_sample_m", 0.05), first.get("truncation_acc_m", 0.5)
    table = Table(title=f"PRBonn protocol (crop to GT box, {100 * voxel:g} cm voxels, "
                        f"truncation {trunc:g} m)")
    for col in ("method", "acc (m)", "comp (m)", "CD-L1 (m)", "threshold", "P (%)", "R (%)",
                "F (%)"):
        table.add_column(col, justify="right" if col != "method" else "left")
    for name, m in results.items():
        pr = m.get("prbonn") or {}
        for t, v in (pr.get("by_threshold") or {}).items():
            table.add_row(name, _num(pr.get("accuracy_m")), _num(pr.get("completeness_m")),
                          _num(pr.get("chamfer_l1_m")), f"{t} m", _pct(v["precision"]),
                          _pct(v["recall"]), _pct(v["fscore"]))
    return table


def surface_table(results: dict[str, dict]) -> Table:
    """Protocol surface: P (mesh samples vs the exact GT mesh), R (GT hit points vs the mesh)
    and F at each threshold, one row per method and threshold."""
    table = Table(title="surface protocol (precision vs the exact GT mesh, recall of the GT "
                        "hit points)")
    for col in ("method", "acc (m)", "comp (m)", "threshold", "P (%)", "R (%)", "F (%)"):
        table.add_column(col, justify="right" if col != "method" else "left")
    for name, m in results.items():
        s = m.get("surface") or {}
        for t, v in (s.get("by_threshold") or {}).items():
            table.add_row(name, _num(s.get("accuracy_m")), _num(s.get("completeness_m")),
                          f"{t} m", _pct(v["precision"]), _pct(v["recall"]), _pct(v["fscore"]))
    return table


def surface_class_table(results: dict[str, dict]) -> Table | None:
    """Protocol surface per GT class: each method's share of the mesh and P at each threshold
    (None when no method has classes to show)."""
    per = {n: (m.get("surface") or {}).get("per_class") for n, m in results.items()}
    per = {n: p for n, p in per.items() if p}
    if not per:
        return None
    ts = list(next(iter(next(iter(per.values())).values()))["by_threshold"])
    table = Table(title="surface protocol per GT class (share of the mesh area, precision)")
    table.add_column("class")
    for name in per:
        table.add_column(f"{name} share (%)", justify="right")
        for t in ts:
            table.add_column(f"{name} P@{t} (%)", justify="right")
    classes = list(dict.fromkeys(c for p in per.values() for c in p))
    for c in classes:
        cells = []
        for p in per.values():
            row = p.get(c) or {}
            cells.append(_pct(row.get("mesh_share")))
            cells += [_pct(((row.get("by_threshold") or {}).get(t) or {}).get("precision"))
                      for t in ts]
        table.add_row(c, *cells)
    return table


def confidence_table(results: dict[str, dict]) -> Table | None:
    """Protocol surface on the faces kept at each vertex-confidence level (``eval.
    surface_confidence_levels``), None when no method was scored so."""
    rows = [(n, lvl, v) for n, m in results.items()
            for lvl, v in ((m.get("surface") or {}).get("by_confidence") or {}).items()]
    if not rows:
        return None
    table = Table(title="surface protocol by vertex confidence (faces at or above the level)")
    for col in ("method", "level", "faces (%)", "threshold", "P (%)", "R (%)", "F (%)"):
        table.add_column(col, justify="right" if col != "method" else "left")
    for name, level, v in rows:
        for t, s in v["by_threshold"].items():
            table.add_row(name, level, _pct(v["face_share"]), f"{t} m", _pct(s["precision"]),
                          _pct(s["recall"]), _pct(s["fscore"]))
    return table


def per_class_table(results: dict[str, dict]) -> Table:
    """Per-class IoU (%) for each method."""
    names: list[str] = []
    for m in results.values():
        for c in (m.get("semantic") or {}).get("per_class", {}):
            if c not in names:
                names.append(c)
    table = Table(title="Per-class IoU (%)")
    table.add_column("class")
    for name in results:
        table.add_column(name, justify="right")
    for c in names:
        table.add_row(c, *[_pct((m.get("semantic") or {}).get("per_class", {}).get(c))
                           for m in results.values()])
    return table


def print_results(results: dict[str, dict], title: str) -> None:
    """The comparison, PRBonn, surface and per-class tables, at least 110 columns wide (they
    need ~105)."""
    con = Console(width=max(Console().width, 110))
    con.print(comparison_table(results, title))
    con.print(prbonn_table(results))
    if any(m.get("surface") for m in results.values()):
        con.print(surface_table(results))
        for extra in (surface_class_table(results), confidence_table(results)):
            if extra is not None:
                con.print(extra)
    notes = {m.get("surface_note") for m in results.values()} - {None}
    for note in sorted(notes):  # real data: one line, not an empty table
        con.print(f"{note}.")
    con.print(per_class_table(results))
