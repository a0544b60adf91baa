"""``quadnav gait PATH.json``: summary, --out, --animate, errors."""

from __future__ import annotations

import json

import numpy as np

from quadnav.cli import main
from quadnav.gait import load_plan


def _path_doc(tmp_path, bezier, status="SUCCESS"):
    doc = {"schema": "quadnav.path/1", "status": status, "frame": "body", "waypoints": [[0, 0]],
           "simplified": [[0, 0]], "bezier": bezier}
    p = tmp_path / "path.json"
    p.write_text(json.dumps(doc))
    return p


def test_gait_command_summary_out_and_animation(tmp_path, capsys):
    p = _path_doc(tmp_path, [[[0, 0], [0.3, 0], [0.6, 0.1]]])
    out, html = tmp_path / "g.npz", tmp_path / "g.html"
    assert main(["gait", str(p), "--gait", "trot", "--out", str(out), "--animate", str(html)]) == 0
    text = capsys.readouterr().out
    assert "steps per leg" in text and "mean speed" in text and "min support margin" in text
    plan = load_plan(out)
    assert plan.gait == "trot" and plan.joint_targets.shape[1:] == (4, 3)
    assert np.allclose(plan.body_pose[-1, :2], [0.6, 0.1], atol=1e-6)
    assert "https://" not in html.read_text()


def test_gait_command_json_summary_and_speed(tmp_path, capsys):
    p = _path_doc(tmp_path, [[[0, 0], [0.2, 0], [0.4, 0]]])
    assert main(["gait", str(p), "--gait", "crawl", "--speed", "0.05", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["gait"] == "crawl" and s["min_feet_down"] == 3 and s["walking_speed_mps"] <= 0.05 + 1e-9


def test_gait_command_errors(tmp_path, capsys):
    p = _path_doc(tmp_path, [], status="NO_PATH")
    assert main(["gait", str(p)]) == 1
    assert "no Bezier curve" in capsys.readouterr().err
    cusp = _path_doc(tmp_path, [[[0, 0], [1, 0], [0, 0]]])
    assert main(["gait", str(cusp)]) == 1
    assert "cusp" in capsys.readouterr().err
    assert main(["gait", str(tmp_path / "missing.json")]) == 1


def test_gait_command_reverse(tmp_path, capsys):
    p = _path_doc(tmp_path, [[[0, 0], [-0.15, 0], [-0.3, 0]]])  # a path behind the robot
    out, html = tmp_path / "r.npz", tmp_path / "r.html"
    assert main(["gait", str(p), "--gait", "crawl", "--reverse", "--out", str(out), "--animate", str(html)]) == 0
    plan = load_plan(out)
    assert np.allclose(plan.body_pose[-1, :2], [-0.3, 0.0], atol=1e-6)
    assert np.allclose(plan.body_pose[:, 5], 0.0, atol=1e-6)  # facing +x all the way: backwards
    assert "backwards along" in html.read_text()
    fwd = tmp_path / "f.npz"
    assert main(["gait", str(p), "--gait", "crawl", "--out", str(fwd)]) == 0  # forwards: the body faces -x
    assert np.allclose(np.abs(load_plan(fwd).body_pose[:, 5]), np.pi, atol=1e-6)
