"""``panomap bench paper``: the paper's mIoU protocol, authors.yaml, the experiment grid, and
the ``--quick`` tables read back from tables.csv."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import numpy as np
import pytest

from panomap.bench.experiments import (
    FULL,
    all_experiments,
    cpu_scaled,
    encodings,
    experiment_config,
    sampling_fractions,
    table_two,
)
from panomap.config import ModelConfig, load_config
from panomap.eval.semantic import miou, miou_paper


def test_miou_paper_drops_0_7_8_and_averages_absent_classes_as_zero():
    gt = np.array([1, 1, 9, 9, 9, 7, 0, 13])
    pred = np.array([1, 9, 9, 9, 7, 1, 5, 13])
    out = miou_paper(gt, pred)
    # Rows and columns 0, 7, 8 go: the bicyclist point predicted car, the road point predicted
    # bicyclist and the unlabelled point are neither hits nor misses. car: tp 1, union 2;
    # road: tp 2, union 3 (the car predicted road); building 1; 14 classes absent count 0.
    assert out["per_class"]["car"] == pytest.approx(1 / 2)
    assert out["per_class"]["road"] == pytest.approx(2 / 3)
    assert out["per_class"]["building"] == pytest.approx(1.0)
    assert out["num_classes"] == 17 and "bicyclist" not in out["per_class"]
    assert out["miou"] == pytest.approx((1 / 2 + 2 / 3 + 1.0) / 17)
    # Over the present classes the same labelling scores far higher (and keeps bicyclist).
    assert miou(gt, pred)["miou"] > out["miou"]


def test_authors_yaml_holds_the_authors_constants_in_metres():
    cfg = load_config("authors")
    unit_m = (311.13929249 + 241.77887551) / 2  # dataio.py fixed KITTI-05 normalisation
    m, s, loss = cfg.model, cfg.sampling, cfg.loss
    assert (m.activation, m.encoding, m.num_frequencies, m.fourier_sigma) == (
        "sine", "fourier", 64, 10.0)
    assert (m.hidden_dim, m.semantic_hidden_dim) == (256, 256)
    assert (s.off_surface_global, s.off_surface_local, s.off_surface_near) == (0.5, 0.27, 0.23)
    assert s.surface_points_per_iter == 160_000 and s.off_surface_points_per_iter is None
    # 75 % of the 160,000 on-surface samples replayed, 9,000 car points, the rest new.
    rest = s.surface_points_per_iter - s.instance_points_per_iter
    assert round(rest * s.replay_old_fraction) == pytest.approx(120_000, abs=10)
    assert s.near_surface_sigma_m == pytest.approx(5e-5 * unit_m, rel=1e-3)
    assert loss.surface_weight == pytest.approx(0.5 * 1e4 / unit_m, rel=1e-3)
    assert loss.off_surface_alpha_per_m == pytest.approx(1e2 / unit_m, rel=1e-3)
    assert (loss.off_surface_weight, loss.normal_weight, loss.eikonal_weight,
            loss.semantic_weight) == (50.0, 5.0, 50.0, 10.0)
    assert cfg.train.learning_rate == 1e-4


def test_table_two_rows_are_the_encodings_the_config_accepts():
    accepted = ModelConfig.model_fields["encoding"].annotation.__args__
    assert encodings() == list(accepted)
    assert [e.labels["encoding"] for e in table_two(FULL)] == list(accepted)
    for exp in table_two(FULL):
        assert experiment_config(exp, FULL).model.encoding == exp.labels["encoding"]


def test_switched_off_layers_give_their_share_to_the_others():
    base = load_config("cpu")
    g_only = sampling_fractions((True, False, False), base)
    assert g_only == {"off_surface_global": 1.0, "off_surface_local": 0.0,
                      "off_surface_near": 0.0}
    gn = sampling_fractions((True, False, True), base)
    assert gn["off_surface_global"] / gn["off_surface_near"] == pytest.approx(0.55 / 0.10)
    assert sum(gn.values()) == pytest.approx(1.0)


def test_gpu_presets_on_the_cpu_keep_their_ratios():
    paper = load_config("paper")
    over = cpu_scaled(paper, FULL)["sampling"]
    r = FULL.surface_points / paper.sampling.surface_points_per_iter
    assert over["surface_points_per_iter"] == FULL.surface_points
    assert over["instance_points_per_iter"] == round(paper.sampling.instance_points_per_iter * r)
    assert over["off_surface_points_per_iter"] is None  # still "as many as on the surface"
    keys = [e.key for e in all_experiments(FULL)]
    assert len(keys) == len(set(keys))  # Table II's Fourier row is Table I's short G+L+N
    assert {"tsdf", "siren", "preset_paper", "preset_authors", "preset_cpu"} <= set(keys)


def _rows(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_quick_bench_writes_four_tables_and_resumes(tiny_city, tmp_path):
    out = tmp_path / "bench"
    cmd = [sys.executable, "-m", "panomap.cli", "bench", "paper", str(tiny_city), "--quick",
           "--out", str(out)]
    done = subprocess.run(cmd, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr[-2000:]
    rows = _rows(out / "tables.csv")
    tables = {r["table"] for r in rows}
    assert tables == {"I", "II", "III", "III-growth", "IV-paper", "IV-prbonn", "IV-surface"}
    surface = {r["row"]: r for r in rows
               if r["table"] == "IV-surface" and r["metric"] == "F@0.1 (%)"}
    assert 0.0 < float(surface["TSDF 0.1 m"]["ours"]) <= 100.0
    t1 = [r for r in rows if r["table"] == "I"]
    assert len({r["row"] for r in t1}) == 8  # 4 samplings x 2 lengths
    assert {r["metric"] for r in t1} == {"CD (m^2)", "mIoU (%)", "mIoU-17 (%)", "F@0.1 (%)",
                                         "F@0.5 (%)"}
    assert all(r["paper"] for r in t1 if r["metric"] in ("CD (m^2)", "mIoU (%)"))
    t2 = {r["row"] for r in rows if r["table"] == "II"}
    assert t2 == set(encodings())
    mem = {r["row"]: float(r["ours"]) for r in rows
           if r["table"] == "III" and r["metric"] == "map (MB)" and r["ours"]}
    assert mem["TSDF 0.1 m"] > mem["panomap (cpu.yaml)"] > 0
    assert mem["SIREN"] < mem["panomap (authors.yaml)"]
    tsdf_f = next(float(r["ours"]) for r in rows if r["table"] == "IV-paper"
                  and r["row"].startswith("TSDF") and r["metric"] == "F (%)")
    assert 50.0 < tsdf_f <= 100.0
    growth = [r for r in rows if r["table"] == "III-growth" and r["metric"] == "TSDF (MB)"]
    assert len(growth) == 3 and float(growth[0]["ours"]) < float(growth[-1]["ours"])
    for n in (1, 2, 3, 4):
        assert (out / f"table{n}.png").stat().st_size > 0
    assert "Ordering:" in (out / "tables.md").read_text()

    # A second run finds every experiment done and trains nothing again.
    results = sorted((out / "results").glob("*.json"))
    stamps = [p.stat().st_mtime_ns for p in results]
    again = subprocess.run(cmd, capture_output=True, text=True)
    assert again.returncode == 0, again.stderr[-2000:]
    assert [p.stat().st_mtime_ns for p in results] == stamps
    assert _rows(out / "tables.csv") == rows
    assert json.loads((out / "bench.json").read_text())["quick"] is True


def test_bench_refuses_data_without_ground_truth(tmp_path):
    done = subprocess.run([sys.executable, "-m", "panomap.cli", "bench", "paper",
                           str(tmp_path), "--quick"], capture_output=True, text=True)
    assert done.returncode == 2
    assert "ground_truth" in done.stderr and "Traceback" not in done.stderr


def test_a_result_made_under_other_settings_is_run_again(tmp_path):
    from dataclasses import replace

    from panomap.bench.experiments import QUICK
    from panomap.bench.runner import load_result, result_path, settings_sha

    def sha(settings) -> str:  # of the cpu.yaml row, as the bench builds it from its settings
        return settings_sha(next(e for e in all_experiments(settings) if e.key == key), settings)

    key = "preset_cpu"
    path = result_path(tmp_path, key)
    path.parent.mkdir(parents=True)
    path.write_text(json.dumps({"key": key, "settings_sha": sha(QUICK)}))
    assert load_result(tmp_path, key, sha(QUICK))["key"] == key
    for other in (replace(QUICK, eval_points=QUICK.eval_points * 10), replace(QUICK, seed=1),
                  replace(QUICK, preset_iterations_per_keyframe=4)):
        assert load_result(tmp_path, key, sha(other)) is None
    # the short-training rows' length does not shape this row
    assert load_result(tmp_path, key, sha(replace(QUICK, short_iterations=3))) is not None
    path.write_text(json.dumps({"key": key}))  # written before results kept their settings
    assert load_result(tmp_path, key, sha(QUICK)) is None
    assert load_result(tmp_path, key) is not None  # --tables-only reads it as it is


def test_table_four_under_protocol_surface_reads_each_methods_scores():
    from panomap.bench.table_surface import table_surface
    from panomap.bench.tables import to_markdown

    exps = [e for e in all_experiments(FULL) if e.key in ("tsdf", "preset_cpu")]

    def scores(f05: float, f10: float) -> dict:
        bt = {t: {"precision": f, "recall": f, "fscore": f}
              for t, f in (("0.05", f05), ("0.1", f10), ("0.2", 1.0))}
        return {"surface": {"by_threshold": bt}, "time_s": 10.0}

    t = table_surface({"tsdf": scores(0.8, 0.9), "preset_cpu": scores(0.7, 0.95)}, exps)
    rows = {r[0]: r for r in t.rows}
    cpu = next(r for name, r in rows.items() if "cpu" in name)
    assert cpu[t.columns.index("F@0.05 (%)")] == pytest.approx(70.0)
    assert cpu[t.columns.index("F@0.1 (%)")] == pytest.approx(95.0)
    assert "TSDF" in t.verdict  # the TSDF has the higher F@0.05 here
    # A map without a GT mesh has no numbers: no verdict rather than a wrong one.
    t = table_surface({"tsdf": scores(0.8, 0.9), "preset_cpu": {"surface": None}}, exps)
    assert t.verdict.startswith("no verdict") and "IV: reconstruction" in to_markdown([t])
