"""The toy example shows claim C1, and `sweep toy` writes its files."""

import json
import math

import pandas as pd
import pytest

from agents import toy
from launcher.cli import main as sweep


@pytest.fixture(scope="module")
def rows():
    return pd.DataFrame(toy.solve())


def by(rows, strategy):
    return rows[rows.strategy == strategy].set_index("delta").sort_index()


def test_oac_goes_bang_bang_as_delta_grows(rows):
    oac = by(rows, "oac")
    assert oac.bound_fraction.is_monotonic_increasing
    assert oac.bound_fraction.loc[0.1] < 0.01 and oac.bound_fraction.loc[1000.0] > 0.99
    # its mean shift is sqrt(2 delta) sigma_T (1-D: Sigma g / ||g||_Sigma = sigma sign g)
    for delta, shift in (oac.mu_E - toy.MU_T).items():
        assert shift == pytest.approx(math.sqrt(2 * delta) * toy.SIGMA_T, rel=1e-9)
    assert oac.kl.values == pytest.approx(list(toy.DELTAS), rel=1e-9)


@pytest.mark.parametrize("strategy", ["ngoac", "oac_reptrick"])
def test_ngoac_and_reptrick_stay_inside_and_beat_oac_for_large_delta(rows, strategy):
    this, oac = by(rows, strategy), by(rows, "oac")
    assert (this.bound_fraction < 0.01).all()
    for delta in (100.0, 1000.0):
        assert this.expected_q_ucb.loc[delta] >= oac.expected_q_ucb.loc[delta]
    # they stop near the maximum of Q_UCB (x = 0.5 in tanh space) whatever delta is
    assert this.tanh_mu_E.loc[1000.0] == pytest.approx(0.5, abs=0.06)
    assert this.expected_q_ucb.loc[1000.0] > 0.97 * 1.25 * toy.SCALE


def test_ngoac_result_stops_growing_with_delta(rows):
    ng = by(rows, "ngoac")
    assert (ng.kl <= ng.index.values * (1 + 1e-9)).all()
    assert ng.mu_E.loc[10.0] == pytest.approx(ng.mu_E.loc[1000.0])  # the bound no longer binds
    assert ng.kl.loc[1000.0] < 10.0


def test_expected_ucb_quadrature_matches_monte_carlo():
    import numpy as np
    import torch

    z = np.random.default_rng(0).standard_normal(400_000)
    a = torch.as_tensor(0.4 + 0.2 * z)[:, None]
    mc = toy.q_ucb(*toy.critics(a), 3.0).mean().item()
    assert toy.expected_ucb(0.4, 0.2, 3.0) == pytest.approx(mc, rel=1e-3)


def test_bound_fraction_closed_form_matches_sampling():
    import numpy as np

    a = 1.5 + 0.6 * np.random.default_rng(1).standard_normal(400_000)
    assert toy.bound_fraction(1.5, 0.6) == pytest.approx(np.mean(np.abs(np.tanh(a)) > 0.95), abs=3e-3)


def test_sweep_toy_writes_its_files(tmp_path, capsys):
    assert sweep(["toy", "--out", str(tmp_path)]) == 0
    printed = capsys.readouterr().out
    for name in ("toy.csv", "toy.json", "toy_raw.png", "toy_raw.pdf", "toy_tanh.png", "toy_tanh.pdf"):
        assert (tmp_path / name).stat().st_size > 1000 or name.endswith((".csv", ".json"))
        assert str(tmp_path / name) in printed
    table = pd.read_csv(tmp_path / "toy.csv")
    assert set(table.columns) >= {"strategy", "delta", "mu_E", "sigma_E", "kl", "expected_q_ucb", "bound_fraction"}
    assert len(table) == 3 * len(toy.DELTAS)
    assert len(json.loads((tmp_path / "toy.json").read_text())["rows"]) == len(table)


@pytest.mark.parametrize(
    "flags, words",
    [
        (["--beta-ub", "nan"], "--beta-ub: exploration: field 'beta_ub' = nan: must be a finite number"),
        (["--beta-ub=-1"], "--beta-ub: exploration: field 'beta_ub' = -1.0: must be a finite number >= 0"),
        (["--out", "{tmp}/a-file"], "--out {tmp}/a-file: not a folder"),
    ],
)
def test_sweep_toy_bad_input_is_one_line_and_exit_2(tmp_path, capsys, flags, words):
    (tmp_path / "a-file").write_text("")
    flags = [f.format(tmp=tmp_path) for f in flags]
    out = ["--out", str(tmp_path / "never")] if "--out" not in flags else []
    assert sweep(["toy", *out, *flags]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"sweep toy: {words.format(tmp=tmp_path)}"]
    assert not (tmp_path / "never").exists()
