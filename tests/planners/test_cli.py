import json

import pytest
import torch

from crowdsim.cli import main

KEYS = {
    "ade", "fde", "mean_ade", "ade_compliant", "fde_compliant", "compliance_cost_ade",
    "gt_velocity_violation_rate", "gt_heading_violation_rate", "velocity_violation_rate",
    "heading_violation_rate", "velocity_violation_mean", "heading_violation_mean", "n_windows",
}  # fmt: skip


@pytest.fixture(scope="module")
def trained(synthetic_data_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("ckpt") / "zara1_syn.pt"
    argv = ["train", "--holdout", "zara1", "--data", str(synthetic_data_dir), "--epochs", "2"]
    argv += ["--rest-augmentation", "0.2", "--lag-augmentation", "0.1"]
    argv += ["--stl-margin", "0.05", "--stl-margin-per-bound"]
    assert main([*argv, "--out", str(out)]) == 0
    return out


def test_train_then_evaluate_end_to_end(trained, synthetic_data_dir, tmp_path, capsys):
    raw = torch.load(trained, weights_only=True)
    assert raw["train_config"]["holdout"] == "zara1" and raw["train_config"]["epochs"] == 2
    assert raw["train_config"]["rest_augmentation"] == 0.2  # stored like the other options
    assert raw["train_config"]["lag_augmentation"] == 0.1
    assert raw["train_config"]["stl_margin_per_bound"] is True
    assert raw["train_config"]["limits"]["dth_max"] > 0  # the envelope it was trained for
    out, plots = tmp_path / "m.json", tmp_path / "plots"
    argv = ["eval-planner", "--checkpoint", str(trained), "--holdout", "zara1"]
    argv += ["--data", str(synthetic_data_dir), "--samples", "5", "--json", str(out)]
    assert main([*argv, "--plots", str(plots)]) == 0
    report = json.loads(out.read_text())
    assert KEYS <= set(report)
    assert {"cvm", "cvm_s", "nostl_projected"} <= set(report["baselines"])
    assert {"ade", "fde"} <= set(report["baselines"]["cvm_s"])
    assert (plots / "fig5a.png").stat().st_size > 0 and (plots / "zara1_stl.npz").exists()
    assert "minADE" in capsys.readouterr().out
    # same seed -> same metrics; an existing --json is kept unless --force
    assert main(argv) == 2
    assert main([*argv, "--force"]) == 0
    assert json.loads(out.read_text())["ade"] == report["ade"]


def test_any_file_in_the_format_can_be_evaluated(trained, synthetic_data_dir, tmp_path):
    f = synthetic_data_dir / "all_data" / "biwi_eth.txt"
    out = tmp_path / "custom.json"
    argv = ["eval-planner", "--checkpoint", str(trained), "--test-files", str(f)]
    assert main([*argv, "--samples", "3", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["test"] == "custom"


def test_existing_output_is_never_overwritten(trained, synthetic_data_dir, capsys):
    before = trained.read_bytes()
    argv = ["train", "--holdout", "zara1", "--data", str(synthetic_data_dir), "--epochs", "1"]
    assert main([*argv, "--out", str(trained)]) == 2
    assert "--force" in capsys.readouterr().err
    assert trained.read_bytes() == before


@pytest.mark.parametrize(
    "argv, message",
    [
        (["train", "--holdout", "atlantis"], "unknown scene"),
        (["train", "--holdout", "univ", "--data", "/nonexistent/eth_ucy"], "no ETH/UCY data"),
        (["train", "--holdout", "univ", "--no-stl", "--alpha", "3"], "exclude"),
        (["eval-planner", "--checkpoint", "/nonexistent.pt", "--holdout", "univ"], "no such"),
        (["eval-planner", "--checkpoint", "mars_stl", "--holdout", "univ"], "shipped"),
        (["eval-planner", "--checkpoint", "univ_stl", "--test-files", "/no/file.txt"], "file"),
        (["eval-planner", "--checkpoint", "univ_stl", "--holdout", "atlantis"], "unknown scene"),
        (["eval-planner", "--checkpoint", "univ_stl", "--holdout", "univ", "--samples", "0"], ">="),
    ],
)
def test_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a default --out lands here, never in the repository
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_train_and_eval_take_an_envelope_by_name(trained, synthetic_data_dir, tmp_path):
    from robot.limits import REGION

    out = tmp_path / "m.json"
    argv = ["eval-planner", "--checkpoint", str(trained), "--holdout", "zara1", "--samples", "2"]
    argv += ["--data", str(synthetic_data_dir), "--json", str(out), "--envelope", "region"]
    assert main(argv) == 0
    limits = json.loads(out.read_text())["limits"]
    assert limits["v_sag_max"] == REGION.v_sag_max and limits["dth_bound"] is not None
    bad = ["train", "--holdout", "zara1", "--data", str(synthetic_data_dir), "--epochs", "1"]
    assert main([*bad, "--envelope", "fast", "--out", str(tmp_path / "x.pt")]) == 2
    assert not (tmp_path / "x.pt").exists()
    assert main([*argv[:-2], "--envelope", "fast", "--force"]) == 2
