"""``forcesense identify`` on what users have: a real UR5 log folder through its mapping.

The whole path of issue 16: ``forcesense identify FOLDER --map ur5_kkufieta --robot ur5 -o
model.json`` on the free-space movement of ``tests/data/ur5_kkufieta`` (Movement_No9 subset),
then ``forcesense estimate`` of another movement (Movement_No10 subset) with ``--drive
model.json``. The subset is short: most gains are undetermined and must fall back on priors
with warnings, never refuse, unless ``--strict``.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from forcesense.cli.identify import parse_priors
from forcesense.cli.main import main
from forcesense.errors import InputError
from forcesense.io.table import read_table
from forcesense.robot.identify_result import DriveIdentification

DATA = Path(__file__).parent / "data" / "ur5_kkufieta"
FREE = DATA / "Movement_No9_Singularity_Free_NoDist"
PUSH = DATA / "Movement_No10_Standstill_ForceSensor_Fx"
JOINTS = ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint",
          "wrist_2_joint", "wrist_3_joint")  # fmt: skip


@pytest.fixture(scope="module")
def model(tmp_path_factory):
    out = tmp_path_factory.mktemp("identify") / "model.json"
    args = ["identify", str(FREE), "--map", "ur5_kkufieta", "--robot", "ur5", "--inertial",
            "off", "--prior", "wrist_3_joint=9.5", "-o", str(out), "--json"]  # fmt: skip
    return out, args


def test_identify_reads_a_log_folder_and_records_what_it_was_identified_from(model, capsys):
    out, args = model
    assert main(args) == 0
    cap = capsys.readouterr()
    payload = json.loads(cap.out)
    ident = DriveIdentification.load(out)
    prov = ident.provenance
    assert prov["inputs"] == [str(FREE)] and prov["mapping"] == "ur5_kkufieta"
    assert prov["robot"] == "ur5" and prov["software"].startswith("forcesense ")
    assert prov["created"].endswith("+00:00") and prov["inertial"] == "off"
    assert set(prov["fit_residual_rms_Nm"]) == set(JOINTS)
    # the undetermined joints fell back on priors, each with a warning naming it
    fell = prov["fell_back_to_priors"]
    assert fell and fell == sorted(ident.prior_std) and "wrist_3_joint" in fell
    for name in fell:
        assert f"warning: {name}:" in cap.err
    j3 = JOINTS.index("wrist_3_joint")
    assert ident.drive.gains[j3] == 9.5 and ident.gains_std[j3] == pytest.approx(0.25 * 9.5)
    assert prov["prior_source"]["wrist_3_joint"] == "--prior"
    assert payload["warnings"] and payload["prior_std"] == ident.prior_std
    # at least one gain identified, with a fit's uncertainty (below the 5 % threshold)
    free = [j for j, n in enumerate(JOINTS) if n not in fell]
    assert free and np.all(ident.gains_std[free] < 0.05 * ident.drive.gains[free])


def test_estimate_takes_the_model_file(model, tmp_path, capsys):
    out, args = model
    if not out.exists():
        assert main(args) == 0
    est = tmp_path / "est.csv"
    assert main(["estimate", str(PUSH), "--map", "ur5_kkufieta", "--robot", "ur5", "--drive",
                 str(out), "-o", str(est), "--quiet", "--json"]) == 0  # fmt: skip
    capsys.readouterr()
    table = read_table(est)
    assert {"t", "wrench_fx", "wrench_fy", "wrench_fz"} <= set(table)
    t = np.asarray(table["t"], float)
    assert 3.4 < t[0] < 3.6 and np.all(np.diff(t) > 0)  # the log's own clock


def test_strict_refuses_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "model.json"
    code = main(["identify", str(FREE), "--map", "ur5_kkufieta", "--robot", "ur5", "--strict",
                 "--inertial", "off", "-o", str(out)])  # fmt: skip
    assert code != 0 and not out.exists()
    err = capsys.readouterr().err
    assert "undetermined" in err or "excitation" in err


def test_bad_input_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "model.json"
    base = ["identify", str(FREE), "--map", "ur5_kkufieta", "--robot", "ur5", "-o", str(out)]
    assert main([*base, "--prior", "elbow=3"]) != 0
    assert "unknown joint 'elbow'" in capsys.readouterr().err
    assert main(["identify", str(FREE), "--robot", "ur5", "-o", str(out)]) != 0
    assert "--map" in capsys.readouterr().err
    assert main([*base[:-1], str(tmp_path / "model.txt")]) != 0
    assert not out.exists() and not (tmp_path / "model.txt").exists()


def test_parse_priors():
    np.testing.assert_array_equal(parse_priors("1,2,3,4,5,6", JOINTS), [1, 2, 3, 4, 5, 6])
    p = parse_priors("elbow_joint=8.5, wrist_1_joint=2", JOINTS)
    assert p[2] == 8.5 and p[3] == 2.0 and np.isnan(p[[0, 1, 4, 5]]).all()
    assert parse_priors(None, JOINTS) is None
    for bad in ("1,2", "elbow_joint=x", "elbow_joint=-1"):
        with pytest.raises(InputError, match="--prior"):
            parse_priors(bad, JOINTS)
