"""Protocol ``surface`` tables from ``panomap eval`` / ``panomap baseline tsdf`` metrics files.

    python benchmarks/surface_quality.py NAME=RUN/metrics.json ... [--gt DATA/ground_truth]
        [--cpu NAME=SECONDS ...]

Prints Markdown: P / R / F at each threshold per method, precision and recall per GT class at
0.05 and 0.1 m, the vertex-confidence sweep of any metrics file that has one
(``--set 'eval.surface_confidence_levels=[...]'``), and with ``--gt`` the ceiling: the exact GT
mesh scored as if it were a method (precision 100 %, recall what an exact surface reaches).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def _pct(x) -> str:
    return "-" if x is None else f"{100 * x:.1f}"


def _ceiling(gt: Path) -> dict:
    from panomap.eval.ground_truth import load_gt_mesh, load_gt_points
    from panomap.eval.surface import surface_protocol

    mesh = load_gt_mesh(gt)
    if mesh is None:
        raise SystemExit(f"{gt}: has no mesh.ply, so there is no ceiling to compute.")
    xyz, ids = load_gt_points(gt)
    return {"surface": surface_protocol(mesh.vertices, mesh.faces, mesh, xyz, ids)}


def headline(results: dict[str, dict], cpu: dict[str, str]) -> str:
    ts = ("0.05", "0.1", "0.2")
    head = "| method | " + " | ".join(f"P / R / F @ {t} m (%)" for t in ts) + " | CPU s |"
    lines = [head, "|---|" + "---:|" * (len(ts) + 1)]
    for name, m in results.items():
        bt = (m.get("surface") or {}).get("by_threshold") or {}
        cells = [" / ".join(_pct((bt.get(t) or {}).get(k)) for k in ("precision", "recall",
                                                                       "fscore")) for t in ts]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {cpu.get(name, '-')} |")
    return "\n".join(lines)


def per_class(results: dict[str, dict]) -> str:
    per = {n: (m.get("surface") or {}).get("per_class") or {} for n, m in results.items()}
    classes = list(dict.fromkeys(c for p in per.values() for c in p))
    cols = [f"{n} {what}" for n in per for what in ("share", "P@0.05", "P@0.1", "R@0.1")]
    lines = ["| class | " + " | ".join(cols) + " |", "|---|" + "---:|" * len(cols)]
    for c in classes:
        cells = []
        for p in per.values():
            row = p.get(c) or {}
            bt = row.get("by_threshold") or {}
            cells += [_pct(row.get("mesh_share")), _pct((bt.get("0.05") or {}).get("precision")),
                      _pct((bt.get("0.1") or {}).get("precision")),
                      _pct((bt.get("0.1") or {}).get("recall"))]
        lines.append(f"| {c} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def sweep(name: str, m: dict) -> str | None:
    levels = (m.get("surface") or {}).get("by_confidence")
    if not levels:
        return None
    lines = ["| min_confidence | faces kept | F@0.05 | P@0.1 | R@0.1 | F@0.1 | pole P / R @0.1 |",
             "|---:|---:|---:|---:|---:|---:|---:|"]
    rows = {"0": {"face_share": 1.0, **m["surface"]}, **levels}
    for level, v in rows.items():
        bt, pole = v["by_threshold"], ((v.get("per_class") or {}).get("pole") or {})
        pb = (pole.get("by_threshold") or {}).get("0.1") or {}
        lines.append(f"| {level} | {_pct(v['face_share'])} | {_pct(bt['0.05']['fscore'])} | "
                     f"{_pct(bt['0.1']['precision'])} | {_pct(bt['0.1']['recall'])} | "
                     f"{_pct(bt['0.1']['fscore'])} | {_pct(pb.get('precision'))} / "
                     f"{_pct(pb.get('recall'))} |")
    return f"{name}, faces kept at each vertex-confidence level:\n\n" + "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("metrics", nargs="+", help="NAME=path/to/metrics.json")
    ap.add_argument("--gt", type=Path, help="A ground_truth folder: add the exact mesh's row.")
    ap.add_argument("--cpu", nargs="*", default=[], help="NAME=CPU seconds, for the table.")
    args = ap.parse_args()
    results = {}
    for item in args.metrics:
        name, _, path = item.partition("=")
        results[name] = json.loads(Path(path).read_text())
    if args.gt is not None:
        results["exact GT mesh (ceiling)"] = _ceiling(args.gt)
    cpu = dict(item.partition("=")[::2] for item in args.cpu)
    print(headline(results, cpu), end="\n\n")
    print(per_class(results), end="\n\n")
    for name, m in results.items():
        table = sweep(name, m)
        if table:
            print(table, end="\n\n")


if __name__ == "__main__":
    main()
