"""Scenario files: TOML in, a validated, frozen ``Scenario`` out.

A scenario file is data, never code. Every table maps onto one frozen dataclass (``schema``); an unknown
key, a wrong type or a bad value is a ``ScenarioError`` (a ``ValueError``) whose one-line message names
the file and the key, e.g. ``recharging.toml: avoidance.time_horizon: expected a number > 0, got -1``.
``reading`` reads the file (size, encoding, nesting, TOML), merges a case and builds the dataclasses;
``checks`` checks the values. The format is documented in ``docs/scenarios.md``.
"""

from covmj.control.behaviours import Coverage, Crossing, Obstacles, Recharging, Sweeping
from covmj.scenario.checks import (DISC_PACKING, MAX_AGENTS, MAX_DURATION, MAX_EXTENT, OBSTACLE_RADIUS_MIN, SIM_DT_MAX,
                                   SIM_DT_MIN, check_duration, convex_polygon)
from covmj.scenario.reading import (MAX_FILE_BYTES, MAX_NESTING, bundled_scenarios, load_scenario, nesting_depth,
                                    read_text, resolve_path, scenario_from_dict)
from covmj.scenario.schema import (BEHAVIOURS, Avoidance, MissionSpace, Physics, Pose, Scenario, ScenarioError,
                                   ScenarioInfo, Sensing, Team, Vec2, agent_radius)

__all__ = [
    "Avoidance", "Coverage", "Crossing", "MissionSpace", "Obstacles", "Physics", "Recharging", "Scenario",
    "ScenarioError", "ScenarioInfo", "Sensing", "Sweeping", "Team", "agent_radius", "bundled_scenarios",
    "check_duration", "convex_polygon", "load_scenario", "nesting_depth", "read_text", "resolve_path",
    "scenario_from_dict", "MAX_AGENTS", "MAX_FILE_BYTES", "MAX_NESTING", "SIM_DT_MAX", "SIM_DT_MIN",
    "BEHAVIOURS", "DISC_PACKING", "MAX_DURATION", "MAX_EXTENT", "OBSTACLE_RADIUS_MIN", "Pose", "Vec2",
]
