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
    assert t.overrides["avoidance"] == {"evade_noncooperative": False, "evasion_counts_cooperative": False,
                                        "soft_border": False, "safety_margin": 0.0, "inflate_by_noise": False}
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


@pytest.mark.parametrize("values", ["sensing.noise=0.01000001,0.01000002", 'teams.epucks.name="a b","a-b"'])
def test_distinct_values_are_distinct_runs(values: str) -> None:
    tasks = expand("smoke_mixed", sets=[values], runs=2, duration=1.0)
    assert len({t.id for t in tasks}) == len(tasks) == 4
    assert all(not t.id.startswith(".") and "/" not in t.id and len(t.id) < 200 for t in tasks)


def test_ids_are_stable_whatever_the_order_of_the_keys_and_readable() -> None:
    a = expand("perturbation", cases=["i"], sets=["sensing.noise=0.01000001", "coverage.gain=2"], runs=1)
    b = expand("perturbation", cases=["i"], sets=["coverage.gain=2", "sensing.noise=0.01000001"], runs=1)
    assert a[0].id == b[0].id and a[0].id.startswith("perturbation_i_covmj_avoid_coverage.gain=2_"
                                                     "sensing.noise=0.01000001_")
    assert a[0].id.endswith("_s0000")
    long = expand("smoke_mixed", sets=[f"teams.epucks.name={'x' * 300}"], runs=1)
    assert len(long[0].id) < 200


def test_quoted_values_keep_their_commas() -> None:
    assert parse_set('teams.epucks.name="a,b",c') == ("teams.epucks.name", ["a,b", "c"])
    assert parse_set("teams.epucks.name='a,\"b',[1, 2],{x = 1}") == ("teams.epucks.name", ['a,"b', [1, 2], {"x": 1}])
    assert parse_set('a.b="x\\",y",z') == ("a.b", ['x",y', "z"])
    assert parse_set("a.b=2024-01-01,bare words") == ("a.b", ["2024-01-01", "bare words"])
    for bad, message in (('a.b="x', "unbalanced"), ("a.b=[1, 2", "unbalanced"), ("a.b=1,,2", "an empty value"),
                         ('a.b="x" y', "cannot read"), ("a.b=1\nc = 2", "a value with control characters")):
        with pytest.raises(ValueError, match=f"--set a.b: {message}"):
            parse_set(bad)


def test_tasks_carry_the_fingerprint_of_the_scenario_and_preset_content(tmp_path) -> None:
    from pathlib import Path

    text = Path(load_scenario("smoke_mixed").path).read_text()
    mine = tmp_path / "mine.toml"
    mine.write_text(text)
    stamp = {t.preset: t.fingerprint for t in expand(str(mine), preset_names=["covmj", "paper"], runs=1)}
    assert stamp["covmj"] != stamp["paper"]
    mine.write_text(text + "\n# an edit\n")
    assert expand(str(mine), runs=1)[0].fingerprint != stamp["covmj"]
    assert expand(str(mine), runs=1)[0].id == expand(str(mine), runs=1)[0].id


def test_a_sweep_has_a_bounded_number_of_runs() -> None:
    with pytest.raises(ValueError, match="--runs: this sweep has 200000 runs; at most 100000 in one call"):
        expand("perturbation", cases=["i"], runs=200_000)


@pytest.mark.parametrize("args, message", [(["--seed0", "-3"], "--seed0: expected an integer in [0, 9223372036854775807], "
                                                               "got -3"),
                                           (["--seed0", str(2**63)], "--seed0: expected an integer in [0, ")])
def test_bad_seeds_are_one_line_before_anything(tmp_path, capsys, args, message) -> None:
    argv = ["sweep", "perturbation", "--case", "i", "--runs", "1", *args, "--out", str(tmp_path / "s"), "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"covmj: error: {message}") and len(err.strip().splitlines()) == 1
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

    from covmj.scenario.schema import all_sections

    tables = {**all_sections(), "coverage": type(load_scenario("recharging").coverage)}
    for key in presets.deviations("paper"):
        section, name = key.split(".")
        assert name in {f.name for f in dataclasses.fields(tables[section])}, key
