"""Task expansion, --set parsing, presets as data: validated before any run."""

from __future__ import annotations

import pytest

from covmj.cli import main
from covmj.experiments import presets
from covmj.experiments.tasks import expand, parse_set
from covmj.scenario import ScenarioError, load_scenario


def test_parse_set_reads_toml_scalars_and_bare_words() -> None:
    assert parse_set("sensing.noise=0.01,0.05") == ("sensing.noise", [0.01, 0.05])
    assert parse_set("avoidance.enabled=true,false") == ("avoidance.enabled", [True, False])
    assert parse_set("teams.robots.count=3") == ("teams.robots.count", [3])
    assert parse_set('sweeping.patterns=["spiral", "spiral"]') == ("sweeping.patterns", [["spiral", "spiral"]])
    assert parse_set("crossing.roadmap_team=humans,robots") == ("crossing.roadmap_team", ["humans", "robots"])
    for bad in ("noise=1", "sensing.noise", "sensing.noise=", "=1"):
        with pytest.raises(ValueError, match="--set"):
            parse_set(bad)


def test_one_task_per_case_preset_avoidance_values_and_seed() -> None:
    tasks = expand("perturbation", cases=["i", "iii"], preset_names=["covmj", "paper"], avoidance="both",
                   sets=["sensing.noise=0.01,0.02,0.03"], runs=2, seed0=5, duration=1.0)
    assert len(tasks) == 2 * 2 * 2 * 3 * 2
    assert len({t.id for t in tasks}) == len(tasks)
    assert {t.seed for t in tasks} == {5, 6}
    t = next(t for t in tasks if t.preset == "paper" and t.params["sensing.noise"] == 0.02)
    assert t.overrides["sensing"] == {"noise": 0.02}
    assert t.overrides["avoidance"] == {"evade_noncooperative": False, "share_evasion": False, "yield_in_lp3": False,
                                        "evasion_counts_cooperative": False, "soft_border": False,
                                        "safety_margin": 0.0, "inflate_by_noise": False}
    assert "recharging" not in t.overrides  # the perturbation scenario has no recharging section
    assert len(expand("perturbation", cases=["all"], runs=1)) == len(load_scenario("perturbation").cases)


def test_presets_are_data_and_apply_to_every_bundled_case() -> None:
    assert presets.names()[0] == "covmj" and "paper" in presets.names()
    assert presets.load("covmj") == {}
    paper = load_scenario("recharging", **presets.for_scenario("paper", load_scenario("recharging")))
    assert paper.recharging.travel_fraction == 1.0
    assert paper.recharging.away_share == 0.0 < load_scenario("recharging").recharging.away_share
    assert paper.avoidance.evasion_counts_cooperative is False
    assert paper.avoidance.evade_noncooperative is False
    assert paper.coverage != load_scenario("recharging").coverage  # eq. (2)'s law (its key may be renamed)
    for name in ("perturbation", "push_through", "sweeping", "recharging"):
        base = load_scenario(name)
        for case in base.cases or (None,):
            loaded = load_scenario(name, case=case)
            load_scenario(name, case=case, **presets.for_scenario("paper", loaded))
    with pytest.raises(ValueError, match="unknown preset 'nope'"):
        presets.load("nope")


def test_unknown_key_is_the_scenario_error_before_any_run(tmp_path, capsys) -> None:
    with pytest.raises(ScenarioError, match=r"sensing\.nois: unknown key"):
        expand("perturbation", cases=["i"], sets=["sensing.nois=1"], runs=1)
    rc = main(["sweep", "perturbation", "--case", "i", "--runs", "1", "--set", "sensing.noise=-1,x",
               "--out", str(tmp_path / "s"), "--quiet"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "sensing.noise" in err
    assert not (tmp_path / "s").exists()


def test_the_paper_preset_is_the_paper_s_method_and_names_what_stays_covmj_s() -> None:
    # r' = r + ε (no margin, no noise), α = 0.5 in sweeping without give-way, eq. (2) deployment.
    sweeping = load_scenario("sweeping", **presets.for_scenario("paper", load_scenario("sweeping")))
    assert sweeping.sweeping.give_way is False and sweeping.sweeping.deploy_by_law is True
    assert sweeping.avoidance.safety_margin == 0.0 and sweeping.avoidance.inflate_by_noise is False
    assert sweeping.coverage.law == "gradient"
    assert "deviations" not in presets.load("paper")
    deviations = presets.deviations("paper")
    assert deviations and all(isinstance(v, str) and v for v in deviations.values())
    assert presets.deviations("covmj") == {}


def test_every_deviation_of_the_paper_preset_names_a_scenario_key() -> None:
    import dataclasses
    import typing

    from covmj.scenario import Scenario

    hints = typing.get_type_hints(Scenario)
    for key in presets.deviations("paper"):
        section, name = key.split(".")
        cls = next(a for a in typing.get_args(hints[section]) or (hints[section],) if a is not type(None))
        fields = {f.name for f in dataclasses.fields(cls)}
        # physics.plant is the kinematic plant's key, which lands with the plant (issue 21)
        assert name in fields or key == "physics.plant", key
