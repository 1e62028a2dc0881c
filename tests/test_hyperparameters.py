"""The appendix's tables come from the config classes: every field, its default, range
and meaning."""

import dataclasses

import pytest

import erl_lite as erl


@pytest.mark.parametrize("algo", list(erl.ALGORITHMS))
def test_every_hyperparameter_is_listed_with_a_meaning(algo):
    table = erl.hyperparameters(algo).set_index("name")
    # every keyword train accepts, nothing else
    assert list(table.index) == erl.valid_overrides(algo)
    assert (table["meaning"].str.len() > 0).all(), table.index[
        table["meaning"] == ""
    ].tolist()


def test_defaults_and_ranges_are_the_code_s():
    td3 = erl.hyperparameters("td3").set_index("name")
    assert (
        td3.loc["policy_delay", "default"] == "2"
        and td3.loc["gamma", "valid"] == "(0, 1]"
    )
    assert td3.loc["buffer_size", "default"] == "1,000,000"
    cem_sac = erl.hyperparameters("cem-sac").set_index("name")
    default = {
        f.name: f.default for f in dataclasses.fields(erl.ALGORITHMS["cem-sac"].config)
    }
    assert cem_sac.loc["elitism", "default"] == str(default["elitism"]) == "True"
    assert "reference code: 1.3" in cem_sac.loc["improve_ratio", "meaning"]
    with pytest.raises(ValueError, match="unknown algorithm 'td4'"):
        erl.hyperparameters("td4")
