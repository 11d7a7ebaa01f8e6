"""Tables I-IV from the bench results: rows with the paper's numbers beside ours.

A :class:`Table` is plain data (title, columns, rows of strings or numbers), written as
Markdown (``tables.md``), as one long CSV (``tables.csv``: table, row, metric, ours, paper) and
drawn by :mod:`panomap.bench.figures`. Each table also states, from the numbers, whether the
paper's ordering holds here.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field

from panomap.bench.experiments import SAMPLINGS, BenchSettings, encodings

# The paper's values (paper.tex Tables I-IV; KITTI, CD in the paper's "m", mIoU and P/R/F in %).
PAPER_T1 = {("short", "G"): (0.25, 67.6), ("short", "G+L"): (2.12, 95.0),
            ("short", "G+N"): (0.65, 95.2), ("short", "G+L+N"): (0.09, 96.6),
            ("long", "G"): (3.33, 72.4), ("long", "G+L"): (4.55, 74.9),
            ("long", "G+N"): (1.00, 96.1), ("long", "G+L+N"): (0.05, 96.3)}
PAPER_T2 = {"fourier": (0.09, 96.6), "positional": (1.05, 77.8),
            "learnable_fourier": (7.17, 90.0), "none": (7.12, 76.0)}
PAPER_T3_MB = {"tsdf": "Voxblox 448.9 / VDBFusion 3012.2", "siren": "1.8",
               "panomap": "4.2"}  # sequence 00
PAPER_T4 = {"tsdf": ("Voxblox", (13.67, 13.16, 13.17, 13.16)),
            "tsdf2": ("VDBFusion", (1.72, 22.31, 30.69, 25.84)),
            "siren": ("SIREN", (1.05, 21.57, 6.55, 10.05)),
            "panomap": ("Ours", (0.05, 96.81, 70.90, 81.86))}


@dataclass
class Table:
    name: str  # I, II, III, III-growth, IV-paper, IV-prbonn
    title: str
    columns: list[str]
    rows: list[list] = field(default_factory=list)  # label cells, then values
    label_columns: int = 1
    paper: dict[tuple[str, str], float | str] = field(default_factory=dict)  # (row, col) -> value
    verdict: str = ""


def _get(d: dict | None, *path):
    for p in path:
        if not isinstance(d, dict):
            return None
        d = d.get(p)
    return d


def _pct(x):
    return None if x is None else 100.0 * x


NO_SURFACE = "no surface"  # the experiment finished but its field has no zero level to mesh


def _quality(r: dict) -> dict:
    """The per-map numbers Tables I, II and IV print."""
    p = r.get("paper") or {}
    if r and r.get("paper") is None:
        return {k: (NO_SURFACE if k != "mIoU (%)" and k != "mIoU-17 (%)" else v) for k, v in
                _quality({**r, "paper": {}}).items()}
    return {"CD (m^2)": p.get("chamfer_sq_m2"), "CD-L1 (m)": p.get("chamfer_l1_m"),
            "mIoU (%)": _pct(_get(r, "semantic", "miou")),
            "mIoU-17 (%)": _pct(_get(r, "semantic", "miou_paper17")),
            "F@0.1 (%)": _pct(_get(p, "by_threshold", "0.1", "fscore")),
            "F@0.5 (%)": _pct(p.get("fscore")),
            "P (%)": _pct(p.get("precision")), "R (%)": _pct(p.get("recall"))}


def _best(rows: list[list], col: int, lower: bool) -> int | None:
    vals = [(r[col], i) for i, r in enumerate(rows) if isinstance(r[col], int | float)]
    if not vals:
        return None
    return (min(vals) if lower else max(vals))[1]


def _missing(rows: list[list], col: int) -> str | None:
    """None when every row has a number in ``col``, else why there is no verdict."""
    done = sum(isinstance(r[col], int | float) or r[col] == NO_SURFACE for r in rows)
    return None if done == len(rows) else f"no verdict: {done} of {len(rows)} rows finished"


def _ordering(rows, labels, col_cd, col_miou, expected: str) -> str:
    why = _missing(rows, col_cd) or _missing(rows, col_miou)
    if why:
        return why
    bcd, bmi = _best(rows, col_cd, True), _best(rows, col_miou, False)
    cd_ok, mi_ok = labels[bcd] == expected, labels[bmi] == expected
    holds = "holds" if cd_ok and mi_ok else ("partly holds" if cd_ok or mi_ok else "does not hold")
    return (f"the paper's ordering ({expected} best) {holds} here: lowest CD {labels[bcd]}, "
            f"highest mIoU {labels[bmi]}")


def table_one(results: dict[str, dict], exps, settings: BenchSettings) -> Table:
    cols = ["length", "sampling", "CD (m^2)", "mIoU (%)", "mIoU-17 (%)", "F@0.1 (%)",
            "F@0.5 (%)"]
    t = Table("I", "Table I: three-layer sampling ablation (cpu_fourier.yaml network)", cols,
              label_columns=2)
    verdicts = []
    for length in ("short", "long"):
        its = settings.short_iterations if length == "short" else settings.long_iterations
        rows, labels = [], []
        for s in SAMPLINGS:
            exp = next(e for e in exps if e.labels.get("sampling") == s
                       and e.labels.get("length") == length and e.labels["encoding"] == "fourier")
            q = _quality(results.get(exp.key) or {})
            label = f"{its} it/kf ('{5 if length == 'short' else 30}')"
            row = [label, s] + [q[c] for c in cols[2:]]
            t.rows.append(row)
            rows.append(row)
            labels.append(s)
            cd, mi = PAPER_T1[(length, s)]
            t.paper[(f"{label}|{s}", "CD (m^2)")] = cd
            t.paper[(f"{label}|{s}", "mIoU (%)")] = mi
        verdicts.append(f"at {its} it/kf " + _ordering(rows, labels, 2, 3, "G+L+N"))
    t.verdict = "; ".join(verdicts) + "."
    return t


def table_two(results: dict[str, dict], exps) -> Table:
    cols = ["encoding", "CD (m^2)", "mIoU (%)", "mIoU-17 (%)", "F@0.1 (%)", "F@0.5 (%)"]
    t = Table("II", "Table II: encodings at the short length (G+L+N sampling)", cols)
    labels = []
    for enc in encodings():
        exp = next(e for e in exps if e.labels.get("encoding") == enc
                   and e.labels.get("length") == "short" and e.labels["sampling"] == "G+L+N")
        q = _quality(results.get(exp.key) or {})
        t.rows.append([enc] + [q[c] for c in cols[1:]])
        labels.append(enc)
        if enc in PAPER_T2:
            t.paper[(enc, "CD (m^2)")], t.paper[(enc, "mIoU (%)")] = PAPER_T2[enc]
    t.verdict = _ordering(t.rows, labels, 1, 2, "fourier") + "."
    return t


def _family(key: str) -> str:
    return "panomap" if key.startswith("preset_") else key


def table_three(results: dict[str, dict], exps, growth: dict | None) -> list[Table]:
    cols = ["method", "map (MB)", "prior (MB)", "map + prior (MB)", "replay points (MB)"]
    t = Table("III", "Table III: map memory on the bench city (MB, 1e6 bytes)", cols)
    prior_mb = _prior_mb()
    for e in (e for e in exps if e.key in ("tsdf", "siren") or e.key.startswith("preset_")):
        r = results.get(e.key) or {}
        mem = r.get("memory") or {}
        mb = None if mem.get("map_bytes") is None else mem["map_bytes"] / 1e6
        prior = prior_mb if e.key.startswith("preset_") else None
        total = None if mb is None else mb + (prior or 0.0)
        rep = mem.get("replay_points_bytes")
        t.rows.append([e.labels["method"], mb, prior, total, None if rep is None else rep / 1e6])
        t.paper[(e.labels["method"], "map + prior (MB)")] = PAPER_T3_MB[_family(e.key)]
    totals = {r[0]: r[3] for r in t.rows if r[3] is not None}
    tsdf = next((v for k, v in totals.items() if k.startswith("TSDF")), None)
    ours = [v for k, v in totals.items() if k.startswith("panomap")]
    if _missing(t.rows, 3):
        t.verdict = _missing(t.rows, 3) + "."
    elif tsdf is not None and ours:
        holds = "holds" if max(ours) < tsdf else "does not hold"
        t.verdict = (f"the paper's ordering (the TSDF far above panomap) {holds} here: "
                     f"TSDF {tsdf:.2f} MB vs panomap {min(ours):.2f}-{max(ours):.2f} MB.")
    tables = [t]
    if growth and growth.get("rows"):
        g = Table("III-growth", f"Table III (growth): memory vs scans on {growth['data']}",
                  ["scans", "keyframes", "TSDF (MB)", "panomap cpu (MB)",
                   "panomap cpu_fourier (MB)",
                   "panomap paper (MB)", "panomap authors (MB)", "SIREN (MB)",
                   "replay cpu.yaml (MB)", "replay unbounded (MB)"])
        for row in growth["rows"]:
            g.rows.append([row["scans"], row["keyframes"]] + [
                None if row.get(k) is None else row[k] / 1e6 for k in (
                    "tsdf_bytes", "model_cpu_bytes", "model_cpu_fourier_bytes",
                    "model_paper_bytes", "model_authors_bytes", "model_siren_bytes",
                    "replay_cpu_bytes", "replay_unbounded_bytes")])
        first, last = growth["rows"][0], growth["rows"][-1]
        grow = last["tsdf_bytes"] / max(first["tsdf_bytes"], 1)
        g.verdict = (f"from {first['scans']} to {last['scans']} scans the TSDF grows {grow:.1f}x "
                     "while every network stays the same size (the paper's claim holds for the "
                     "map; the replay memory that trains it grows too, up to its cap in "
                     "cpu.yaml and without bound in authors.yaml).")
        tables.append(g)
    return tables


def _prior_mb() -> float | None:
    """float32 MB of the shipped car prior: decoder parameters and training latents."""
    from panomap.config import Config
    from panomap.errors import DataError
    from panomap.instance.pipeline import resolve_prior
    from panomap.instance.prior import CarPrior

    try:
        prior = CarPrior.load(resolve_prior(Config().instance.prior_path))
    except DataError:  # no prior here: the column stays empty rather than invented
        return None
    n = sum(t.numel() for t in prior.decoder.state_dict().values()) + prior.latents.numel()
    return 4 * n / 1e6


def table_four(results: dict[str, dict], exps) -> list[Table]:
    keys = [e for e in exps if e.key in ("tsdf", "siren") or e.key.startswith("preset_")]
    cols = ["method", "CD (m^2)", "P (%)", "R (%)", "F (%)"]
    t = Table("IV-paper", "Table IV: reconstruction at 0.5 m, paper protocol", cols)
    for e in keys:
        q = _quality(results.get(e.key) or {})
        t.rows.append([e.labels["method"], q["CD (m^2)"], q["P (%)"], q["R (%)"], q["F@0.5 (%)"]])
        fam = _family(e.key)
        names = ["tsdf", "tsdf2"] if fam == "tsdf" else [fam]
        for c, col in enumerate(cols[1:]):
            vals = [f"{PAPER_T4[n][0]} {PAPER_T4[n][1][c]}" for n in names]
            t.paper[(e.labels["method"], col)] = " / ".join(vals)
    best = _best(t.rows, 4, lower=False)
    if _missing(t.rows, 4):
        t.verdict = _missing(t.rows, 4) + "."
    elif best is not None:
        winner = t.rows[best][0]
        holds = "holds" if winner.startswith("panomap") else "does not hold"
        t.verdict = (f"the paper's ordering (panomap best in F) {holds} here: the highest "
                     f"F@0.5 is {winner}'s.")
    p = Table("IV-prbonn", "Table IV: PRBonn protocol (crop, 5 cm voxels, 0.5 m truncation)",
              ["method", "CD-L1 (m)", "P@0.5 (%)", "R@0.5 (%)", "F@0.5 (%)", "F@0.2 (%)",
               "F@0.1 (%)"])
    for e in keys:
        pr = (results.get(e.key) or {}).get("prbonn") or {}
        bt = pr.get("by_threshold") or {}
        p.rows.append([e.labels["method"], pr.get("chamfer_l1_m"),
                       _pct(_get(bt, "0.5", "precision")), _pct(_get(bt, "0.5", "recall")),
                       _pct(_get(bt, "0.5", "fscore")), _pct(_get(bt, "0.2", "fscore")),
                       _pct(_get(bt, "0.1", "fscore"))])
    best = _best(p.rows, 6, lower=False)
    if _missing(p.rows, 6):
        p.verdict = _missing(p.rows, 6) + "."
    elif best is not None:
        p.verdict = (f"at 0.1 m the best F is {p.rows[best][0]}'s (P@0.5 is 100 % by "
                     "construction here: accuracy distances over the 0.5 m truncation are "
                     "dropped).")
    return [t, p]


def build_tables(results, exps, settings, growth) -> list[Table]:
    return ([table_one(results, exps, settings), table_two(results, exps)]
            + table_three(results, exps, growth) + table_four(results, exps))


def _cell(x) -> str:
    if x is None:
        return "-"
    if isinstance(x, float):
        return f"{x:.4f}" if abs(x) < 1 else f"{x:.2f}"
    return str(x)


def to_markdown(tables: list[Table], header: str = "") -> str:
    out = io.StringIO()
    if header:
        out.write(header.rstrip() + "\n\n")
    for t in tables:
        paper_cols = sorted({c for _, c in t.paper}, key=t.columns.index)
        cols = t.columns + [f"paper {c}" for c in paper_cols]
        out.write(f"### {t.title}\n\n| " + " | ".join(cols) + " |\n")
        out.write("|" + "|".join("---" if i < t.label_columns else "---:"
                                 for i in range(len(cols))) + "|\n")
        for row in t.rows:
            key = "|".join(str(c) for c in row[: t.label_columns])
            paper = [t.paper.get((key, c)) for c in paper_cols]
            out.write("| " + " | ".join(_cell(c) for c in row + paper) + " |\n")
        if t.verdict:
            out.write(f"\nOrdering: {t.verdict}\n")
        out.write("\n")
    return out.getvalue()


def to_csv(tables: list[Table]) -> str:
    """Long format: one line per (table, row, metric) with ours and the paper's value."""
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(["table", "row", "metric", "ours", "paper"])
    for t in tables:
        for row in t.rows:
            key = "|".join(str(c) for c in row[: t.label_columns])
            for col, val in zip(t.columns[t.label_columns:], row[t.label_columns:], strict=True):
                paper = t.paper.get((key, col))
                w.writerow([t.name, key, col, "" if val is None else val,
                            "" if paper is None else paper])
    return buf.getvalue()
