"""Scenario files: every bundled file validates, cases merge, and each bad file gives its one-line error."""

from __future__ import annotations

import re
import textwrap
from pathlib import Path

import pytest

from covmj.scenario import BEHAVIOURS, ScenarioError, bundled_scenarios, load_scenario
from covmj.control.behaviours import REGISTRY

try:
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

BASE = """
[scenario]
duration = 2.0
[mission_space]
polygon = [[0, 0], [1, 0], [1, 1], [0, 1]]
[[teams]]
name = "a"
model = "khepera3"
count = 2
start_poses = [[0.2, 0.2, 0.0], [0.7, 0.7, 0.0]]
"""


def write(tmp_path: Path, text: str, name: str = "bad.toml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def _flat(table: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in table.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _as_toml(value):
    return [_as_toml(v) for v in value] if isinstance(value, tuple) else value


@pytest.mark.parametrize("path", bundled_scenarios(), ids=lambda p: p.stem)
def test_bundled_files_validate_and_every_case_applies_its_values(path: Path) -> None:
    scenario = load_scenario(path)
    assert scenario.teams and scenario.region.area > 0
    raw = tomllib.loads(path.read_text())
    assert scenario.cases == tuple(raw.get("cases", {}))
    for case, table in raw.get("cases", {}).items():
        loaded = load_scenario(path, case=case)
        for key, value in _flat(table).items():
            section, *rest = key.split(".")
            if section == "teams":
                team_name, field = rest
                holder = next(t for t in loaded.teams if t.name == team_name)
            else:
                holder, field = getattr(loaded, section), rest[0]
            assert _as_toml(getattr(holder, field)) == value, (case, key)


def test_base_file_loads(tmp_path: Path) -> None:
    s = load_scenario(write(tmp_path, BASE, "ok.toml"))
    assert s.name == "ok" and s.duration == 2.0 and s.teams[0].count == 2
    assert s.avoidance.alpha_cooperative == 0.5  # defaults fill what the file leaves out


def test_cases_and_overrides_merge(tmp_path: Path) -> None:
    text = BASE + '\n[cases.noisy]\nsensing.noise = 0.05\nteams.a.max_speed = 0.1\n'
    path = write(tmp_path, text, "cases.toml")
    s = load_scenario(path, case="noisy", duration=5.0, avoidance={"time_horizon": 3.0})
    assert (s.sensing.noise, s.teams[0].max_speed, s.duration, s.avoidance.time_horizon) == (0.05, 0.1, 5.0, 3.0)
    assert load_scenario(path).sensing.noise == 0.0
    with pytest.raises(ScenarioError, match=r"cases.toml: case 'loud' not found"):
        load_scenario(path, case="loud")


BAD = [
    # (what, replacement applied to BASE, key expected in the message)
    ("unknown key", ("duration = 2.0", "duration = 2.0\ndurration = 3"), r"scenario\.durration: unknown key"),
    ("a removed key", ("count = 2", "count = 2\ncooperative = false"), r"teams\[0\]\.cooperative: unknown key"),
    ("unknown table", ("[scenario]", "[physic]\nsim_dt = 0.1\n[scenario]"), r"physic: unknown table"),
    ("wrong type", ("duration = 2.0", 'duration = "long"'), r"scenario\.duration: expected a finite number"),
    ("bool for int", ("count = 2", "count = true"), r"teams\[0\]\.count: expected an integer"),
    ("unknown model", ('model = "khepera3"', 'model = "roomba"'), r"teams\[0\]\.model: unknown model 'roomba'"),
    ("start outside", ("[0.7, 0.7, 0.0]", "[0.98, 0.7, 0.0]"), r"teams\[0\]\.start_poses\[1\]: .*not inside"),
    ("overlapping starts", ("[0.7, 0.7, 0.0]", "[0.25, 0.2, 0.0]"), r"teams\[0\]\.start_poses\[1\]: .*overlaps"),
    ("negative speed", ("count = 2", "count = 2\nmax_speed = -0.1"), r"teams\[0\]\.max_speed: expected a number > 0"),
    ("speed above the model's", ("count = 2", "count = 2\nmax_speed = 0.5"),
     r"teams\[0\]\.max_speed: expected at most the khepera3's top speed 0\.298 m/s"),
    ("non-convex", ("[[0, 0], [1, 0], [1, 1], [0, 1]]", "[[0, 0], [1, 0], [0.5, 0.2], [1, 1], [0, 1]]"),
     r"mission_space\.polygon: expected a convex polygon"),
    ("self-intersecting", ("[[0, 0], [1, 0], [1, 1], [0, 1]]", "[[0, 0], [1, 1], [1, 0], [0, 1]]"),
     r"mission_space\.polygon: expected a simple polygon"),
    ("too few vertices", ("[[0, 0], [1, 0], [1, 1], [0, 1]]", "[[0, 0], [1, 0]]"),
     r"mission_space\.polygon: expected at least 3 vertices"),
    ("ctrl_dt not a multiple", ("[scenario]", "[physics]\nsim_dt = 0.002\nctrl_dt = 0.051\n[scenario]"),
     r"physics\.ctrl_dt: expected a whole number of physics steps \(physics\.sim_dt = 0\.002 s\), e\.g\. 0\.05 or 0\.052"),
    ("negative noise", ("[scenario]", "[sensing]\nnoise = -0.01\n[scenario]"), r"sensing\.noise: expected a number >= 0"),
    ("alpha out of range", ("[scenario]", "[avoidance]\nalpha_cooperative = 1.5\n[scenario]"),
     r"avoidance\.alpha_cooperative: expected a number in \[0, 1\]"),
    ("wrong pose count", ("count = 2", "count = 3"), r"teams\[0\]\.start_poses: expected 3 poses"),
    ("unknown behaviour", ('model = "khepera3"', 'model = "khepera3"\nbehaviour = "dance"'),
     r"teams\[0\]\.behaviour: unknown behaviour 'dance'"),
    ("missing use-case table", ('model = "khepera3"', 'model = "khepera3"\nbehaviour = "recharging"'),
     r"recharging: missing table"),
    ("missing sweeping table", ('model = "khepera3"', 'model = "khepera3"\nbehaviour = "pair_sweeping"'),
     r"sweeping: missing table: teams with behaviour 'pair_sweeping' need \[sweeping\]"),
    ("unknown coverage law", ("[scenario]", '[coverage]\nlaw = "lloyd"\n[scenario]'),
     r"coverage\.law: expected one of 'centroid', 'gradient', got 'lloyd'"),
    ("radius on a robot", ("count = 2", "count = 2\nradius = 0.1"), r"teams\[0\]\.radius: only obstacle teams"),
    ("not TOML", ("[scenario]", "[scenario"), r"not valid TOML"),
    ("evasion horizon", ("[scenario]", "[avoidance]\nevasion_horizon = 0\n[scenario]"),
     r"avoidance\.evasion_horizon: expected a time in \[0\.05, 3600\] s \(at least one control period"),
    ("evasion switch", ("[scenario]", "[avoidance]\nevade_noncooperative = 1\n[scenario]"),
     r"avoidance\.evade_noncooperative: expected true or false"),
    ("cooperative evasion horizon", ("[scenario]", "[avoidance]\nevasion_cooperative_horizon = -1\n[scenario]"),
     r"avoidance\.evasion_cooperative_horizon: expected a time in \[0\.05, 3600\] s"),
    ("cooperative evasion switch", ("[scenario]", "[avoidance]\nevasion_counts_cooperative = \"yes\"\n[scenario]"),
     r"avoidance\.evasion_counts_cooperative: expected true or false"),
]


@pytest.mark.parametrize("what,change,pattern", BAD, ids=[b[0] for b in BAD])
def test_bad_file_gives_one_line_error_naming_file_and_key(tmp_path: Path, what: str, change, pattern: str) -> None:
    old, new = change
    assert old in BASE
    path = write(tmp_path, BASE.replace(old, new, 1))
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    message = str(info.value)
    assert "\n" not in message
    assert message.startswith("bad.toml: "), message
    assert re.search(pattern, message), message


def test_missing_file_lists_bundled_scenarios() -> None:
    with pytest.raises(ScenarioError, match=r"no such scenario file .*recharging"):
        load_scenario("no_such_scenario")


@pytest.mark.parametrize("share", [-0.1, 0.6])
def test_recharging_away_share_must_be_a_share_up_to_half(share: float) -> None:
    with pytest.raises(ScenarioError, match=r"recharging\.toml: recharging\.away_share: expected a share in \[0, 0\.5\]"):
        load_scenario("recharging", recharging={"away_share": share})


@pytest.mark.parametrize("fraction", [0.0, 1.5])
def test_recharging_travel_fraction_must_be_a_fraction(fraction: float) -> None:
    with pytest.raises(ScenarioError, match=r"recharging\.toml: recharging\.travel_fraction: expected a fraction in \(0, 1\]"):
        load_scenario("recharging", recharging={"travel_fraction": fraction})


def test_obstacle_pool_too_small_is_an_error() -> None:
    with pytest.raises(ScenarioError, match=r"teams\[1\]\.count: a pool of 3 obstacles is too small"):
        load_scenario("perturbation", case="vi", teams={"obstacles": {"count": 3}})


def test_the_registry_is_the_list_of_behaviours() -> None:
    assert BEHAVIOURS == tuple(REGISTRY)
    assert set(BEHAVIOURS) == {"coverage", "recharging", "pair_sweeping", "crossing", "obstacles", "idle"}


def test_coverage_law_key_and_its_deprecated_name(tmp_path: Path) -> None:
    assert load_scenario(write(tmp_path, BASE, "ok.toml")).coverage.law == "centroid"
    law = write(tmp_path, BASE.replace("[scenario]", '[coverage]\nlaw = "gradient"\n[scenario]'), "law.toml")
    assert load_scenario(law).coverage.law == "gradient"
    for old, new in (("true", "gradient"), ("false", "centroid")):
        path = write(tmp_path, BASE.replace("[scenario]", f"[coverage]\nmass_weighted = {old}\n[scenario]"), "old.toml")
        with pytest.warns(FutureWarning, match=r"^old\.toml: coverage\.mass_weighted is deprecated") as seen:
            assert load_scenario(path).coverage.law == new
        assert "\n" not in str(seen[0].message)
    both = write(tmp_path, BASE.replace("[scenario]", '[coverage]\nmass_weighted = true\nlaw = "gradient"\n[scenario]'),
                 "both.toml")
    with pytest.warns(FutureWarning), pytest.raises(ScenarioError, match=r"^both\.toml: coverage\.mass_weighted: give"):
        load_scenario(both)


def test_crossing_needs_a_coverage_team_for_its_roadmap() -> None:
    with pytest.raises(ScenarioError, match=r"^push_through\.toml: crossing\.roadmap_team: expected the name of a "
                                            r"coverage team, got 'pioneers'$"):
        load_scenario("push_through", crossing={"roadmap_team": "pioneers"})


def test_sweeping_team_count_must_fill_its_groups() -> None:
    with pytest.raises(ScenarioError, match=r"^sweeping\.toml: teams\[0\]\.count: expected a multiple of the group size 2, "
                                            r"got 5$"):
        poses = [list(p) for p in load_scenario("sweeping").teams[0].start_poses[:5]]
        load_scenario("sweeping", teams={"sweepers": {"count": 5, "start_poses": poses}})


@pytest.mark.parametrize("text, depth", [
    ("a.b.c = 1", 2),
    ('s = "a.b.c [[[[ {{{ \\" ]]"\nx = 1.5', 0),  # strings and floats do not nest
    ("s = '''[[[\n]]]'''\n# [[[[[[ a.b.c.d\n", 0),  # nor literal strings and comments
    ("[a.b]\nx = [[1.0, 2.0], [3.0, 4.0]]", 2),
    ("x = {a.b = {c.d = 1}}", 4),
    ("[[teams]]\nname = 'x'", 2),
])
def test_nesting_depth_counts_tables_arrays_and_dotted_keys(text: str, depth: int) -> None:
    from covmj.scenario import nesting_depth

    assert nesting_depth(text)[0] == depth


def test_bundled_files_nest_far_below_the_limit() -> None:
    from covmj.scenario import MAX_NESTING, nesting_depth

    for path in bundled_scenarios():
        assert nesting_depth(path.read_text())[0] <= 4 < MAX_NESTING


def test_behaviour_tables_come_from_the_registry(monkeypatch) -> None:
    """A new behaviour is one class: its table is read, typed and checked with no edit in covmj/scenario/."""
    import dataclasses

    from covmj.control.behaviours import Behaviour, Recharging
    from covmj.scenario import scenario_from_dict

    @dataclasses.dataclass(frozen=True)
    class Dance:
        tempo: float = 1.0

    class Dancing(Behaviour):
        kind, section, config = "dancing", "dance", Dance

        @classmethod
        def check(cls, config, teams, region, checks) -> None:
            checks.positive(config.tempo, "dance.tempo")

    monkeypatch.setitem(REGISTRY, "dancing", Dancing)
    raw = tomllib.loads(BASE.replace('model = "khepera3"', 'model = "khepera3"\nbehaviour = "dancing"') +
                        "\n[dance]\ntempo = 2.0\n")
    s = scenario_from_dict(raw, where="d.toml")
    assert s.dance == Dance(2.0) and s.section(Dance) == Dance(2.0) and s.section("dance") == Dance(2.0)
    assert s.recharging is None and s.section(Recharging) is None
    with pytest.raises(ScenarioError, match=r"^d\.toml: dance\.tempo: expected a number > 0, got -1$"):
        scenario_from_dict({**raw, "dance": {"tempo": -1.0}}, where="d.toml")
    with pytest.raises(ScenarioError, match=r"^d\.toml: dance\.tmpo: unknown key"):
        scenario_from_dict({**raw, "dance": {"tmpo": 1.0}}, where="d.toml")
    assert s.replace(dance=None).dance is None and s.replace(dance=Dance(3.0)).section(Dance).tempo == 3.0


def test_the_recharging_table_is_typed_and_read_by_name() -> None:
    from covmj.control.behaviours import Recharging

    s = load_scenario("recharging")
    assert isinstance(s.section(Recharging), Recharging) and s.recharging is s.section(Recharging)
    assert load_scenario("sweeping").recharging is None
    with pytest.raises(AttributeError):
        s.no_such_table  # noqa: B018
