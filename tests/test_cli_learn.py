"""forcesense dataset generate / train / evaluate, end to end with --json."""

import json

import pytest

from forcesense.cli.main import main

pytest.importorskip("torch")


def run(capsys, *argv):
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def test_generate_train_evaluate(tmp_path, capsys):
    data, model = tmp_path / "data", tmp_path / "est.npz"
    code, out, _ = run(capsys, "dataset", "generate", "-o", str(data), "-n", "4",
                       "--duration", "1.5", "--links", "panda_hand", "--contact-rate", "1",
                       "--workers", "2", "--json")  # fmt: skip
    assert code == 0
    got = json.loads(out)
    assert len(got["recordings"]) == 4 and got["samples"] == 6000
    assert (data / "dataset.json").is_file() and len(list(data.glob("*.npz"))) == 4
    code, out, _ = run(capsys, "train", str(data), "-o", str(model), "--hybrid", "--epochs",
                       "3", "--members", "2", "--sweep", "4;16,16", "--onnx",
                       str(tmp_path / "onnx"), "--json")  # fmt: skip
    assert code == 0
    got = json.loads(out)
    assert [s["hidden"] for s in got["sweep"]] in ([[4], [16, 16]], [[16, 16], [4]])
    assert got["sweep"][0]["val_loss"] <= got["sweep"][1]["val_loss"]
    assert got["hybrid"] and got["test"]["rmse"] > 0 and "model_based_rmse" in got["test"]
    assert model.is_file() and len(got["onnx"]) == 2
    code, out, _ = run(capsys, "evaluate", str(model), str(data), "--json")
    assert code == 0
    got = json.loads(out)
    assert got["recordings"] == 4 and set(got["rmse_per_output"]) == {
        f"panda_joint{i}" for i in range(1, 8)}  # fmt: skip
    code, out, _ = run(capsys, "evaluate", str(model), str(data))
    assert code == 0 and "RMSE" in out


def test_clear_errors(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    code, _, err = run(capsys, "train", str(empty), "-o", str(tmp_path / "m.npz"))
    assert code == 2 and "no .npz recordings" in err
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    code, _, err = run(capsys, "evaluate", str(bad), str(empty))
    assert code == 2 and "bad.npz" in err
    code, _, err = run(capsys, "dataset", "generate", "-o", str(tmp_path / "x"), "-n", "1",
                       "--duration", "0.2")  # fmt: skip
    assert code == 2 and "duration" in err
