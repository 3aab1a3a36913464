"""Baseline policies: the paper's perturbation cases (i)-(vi) inside Perturbation-v0 (and their obstacle processes
inside v1), a random one, doing nothing, and (Perturbation-v1) ``Lane``, a policy of seven numbers, and
``Squeeze``, a scripted adversary among them, and ``Hopper``, a feedback policy of six numbers that shakes a
settled team until it rests at a low enough coverage cost.

``PaperCase(env, "iv")`` replays case (iv) of ``scenarios/perturbation.toml`` through the env's action:
the case's sensing noise, and obstacles of the case's size entering at the case's rate from
``obstacles.start_time`` until ``obstacles.stop_time``, at random x (the policy's own generator), so a
learned experimenter has something to beat. The cases' numbers are read from the scenario file.
Entries happen at decision steps, so a rate whose period is not a multiple of ``decision_period``
is rounded to the next step; the entry x comes from the policy's generator, not the simulation's, so
an env episode is the case's perturbation process, not a bitwise replay of ``covmj run``. In Perturbation-v1
(whose noise is the episode's, not an action) it sends the case's obstacles only: one draw of the process that
``reset(options={"case": ...})`` draws from the seed (``covmj.envs.rehearsal`` rehearses several such draws).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Any, Callable, Sequence

import numpy as np

from covmj.envs import _common
from covmj.envs.perturbation import NOISE_RANGE, obstacle_team, paper_scenario
from covmj.scenario import agent_radius

Policy = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class CaseParams:
    noise: float  # m
    rate: float  # obstacles per s
    radius: float  # m
    start_time: float  # s
    stop_time: float  # s


def paper_cases() -> dict[str, CaseParams]:
    """The cases of ``scenarios/perturbation.toml`` as policy parameters (each case loaded and checked)."""
    out = {}
    for name in paper_scenario().cases:
        case = paper_scenario(name)
        ob = case.obstacles
        out[name] = CaseParams(noise=float(case.sensing.noise), rate=float(ob.rate),
                               radius=float(agent_radius(obstacle_team(case))), start_time=float(ob.start_time),
                               stop_time=float(ob.stop_time))
    return out


class PaperCase:
    """The fixed policy of one paper case; call ``reset(seed)`` at each episode start. ``stop_time`` (s) replaces
    the case's (20 s): the same obstacle process kept up for longer, e.g. for a whole longer perturbation window."""

    def __init__(self, env: Any, case: str, seed: int = 0, stop_time: float | None = None) -> None:
        cases = paper_cases()
        if case not in cases:
            raise ValueError(f"case: expected one of {', '.join(cases)}, got {case!r}")
        self.task = env.unwrapped.task
        self.params = cases[case] if stop_time is None else replace(cases[case],
                                                                    stop_time=_common.positive(stop_time, "stop_time"))
        self.case = case
        self.reset(seed)

    def reset(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.next_time = self.params.start_time

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        t, p, L = self.task, self.params, self.task.layout
        now = (1.0 - float(obs[L.time_left])) * t.episode_seconds
        lo, hi = NOISE_RANGE
        size = 2 * (p.radius - t.r_small) / (t.r_large - t.r_small) - 1 if t.r_large > t.r_small else 1.0
        action = np.zeros(t.action_size, dtype=np.float32)
        action[0] = -1.0
        action[2] = np.clip(size, -1, 1)
        if getattr(t, "control_noise", False):  # Perturbation-v0's noise action (v1's noise is the episode's)
            action[3] = np.clip(2 * (p.noise - lo) / (hi - lo) - 1, -1, 1)
        if p.rate > 0 and now >= self.next_time - 1e-6 and self.next_time < p.stop_time - 1e-9:
            action[0], action[1] = 1.0, free_entry(t, obs, self.rng, p.radius)
            while self.next_time <= now + 1e-6:  # at most one entry per decision step
                self.next_time += 1.0 / p.rate
        return action



def free_entry(t: Any, obs: np.ndarray, rng: np.random.Generator, radius: float) -> float:
    """A random entry (in [-1, 1]) from ``rng`` clear of the others for the env task ``t``, as the scenario's
    stream draws it: in Perturbation-v0 clear of the obstacles still entering (the observation's), in v1 of every
    entry scheduled (its ``case_schedule`` rule, ``entry_fits``)."""
    if hasattr(t, "entry_fits"):
        clear: Callable[[float], bool] = lambda u: t.entry_fits(u, radius)  # noqa: E731
    else:
        ob = obs[t.layout.obstacles].reshape(-1, 4)
        active = ob[:, 3] > 0
        xy, radii = ob[active, :2] * t.frame.half + t.frame.centre, ob[active, 2] * t.r_large
        clear = lambda u: t.entry_clear(t.entry_x(u, radius), radius, xy, radii)  # noqa: E731
    u = 0.0
    for _ in range(1000):
        u = float(rng.uniform(-1, 1))
        if clear(u):
            break
    return u


class RandomPolicy:
    """Uniform random actions from the env's action space (seeded)."""

    def __init__(self, env: Any, seed: int = 0) -> None:
        self.space = env.action_space
        self.reset(seed)

    def reset(self, seed: int = 0) -> None:
        self.space.seed(seed)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.space.sample()


class DoNothing:
    """No obstacle ever enters (and, in Perturbation-v0, the lowest noise): the unperturbed episode."""

    def __init__(self, env: Any, seed: int = 0) -> None:
        self.size = env.action_space.shape[0]

    def reset(self, seed: int = 0) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return -np.ones(self.size, dtype=np.float32)


def numbers_of(theta: Sequence[float], params: tuple[str, ...], policy: str) -> np.ndarray:
    """``theta`` as an array of one finite number per name in ``params`` (else a ValueError naming ``policy``)."""
    out = np.asarray(theta, dtype=float)
    if out.shape != (len(params),) or not np.all(np.isfinite(out)):
        raise ValueError(f"{policy} theta: expected {len(params)} finite numbers {params}, got {out!r}")
    return out


class Lane:
    """A Perturbation-v1 policy of seven numbers ``theta`` (``Lane.PARAMS``): each decision step it picks one robot
    and may enter an obstacle in that robot's lane, below it, so that the robot must dodge sideways.

    Positions and velocities are the observation's (the mission space mapped onto [-1, 1], velocities over the
    top speed). The target is the robot of lowest score ``border (1 - |x|) + height (y + 1) + speed |v|``; the
    entry x is its x moved ``offset`` large radii toward the centre (> 0: its way out is toward the border it is
    nearest); ``size`` is the action's size in [-1, 1]; an obstacle enters when ``enter + late (1 - time left)``
    is positive. ``examples/train_perturber.py`` learns ``theta`` with CMA-ES; ``Squeeze`` is one hand-set
    ``theta``. A deterministic function of the observation (``seed`` unused), so it pickles and forks.
    """

    PARAMS = ("border", "height", "speed", "offset", "size", "enter", "late")

    def __init__(self, env: Any, theta: Sequence[float] = (0.0,) * 7, seed: int = 0) -> None:
        self.task = env.unwrapped.task
        self.theta = numbers_of(theta, self.PARAMS, "Lane")

    def reset(self, seed: int = 0) -> None:
        pass

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        t, (border, height, speed, offset, size, enter, late) = self.task, self.theta
        robots = np.asarray(obs[t.layout.robots], dtype=float).reshape(-1, 4)
        score = border * (1 - np.abs(robots[:, 0])) + height * (robots[:, 1] + 1) + speed * np.hypot(
            robots[:, 2], robots[:, 3])
        target = robots[int(np.argmin(score))]
        x = float(t.frame.centre[0] + target[0] * t.frame.half[0])  # m
        x -= offset * t.r_large * (1.0 if target[0] >= 0 else -1.0)  # toward the centre
        size = float(np.clip(size, -1, 1))
        radius = t.r_small + (size + 1) / 2 * (t.r_large - t.r_small)
        x0, x1 = t.entry_x(-1.0, radius), t.entry_x(1.0, radius)
        go = enter + late * (1 - float(obs[t.layout.time_left]))
        return np.array([1.0 if go > 0 else -1.0, np.clip(2 * (x - x0) / (x1 - x0) - 1, -1, 1), size],
                        dtype=np.float32)


class Squeeze(Lane):
    """A scripted adversary for Perturbation-v1 (a hand-set ``Lane``): every decision step a large obstacle enters
    right below the robot nearest a side border (and, among those, the lower one), in its lane, so that it can
    dodge only toward the border. The robots' avoidance then pins it between the obstacle and the border.

    The robot scored lowest by ``(1 - |x|) + bias * (y + 1)`` (positions in the observation's [-1, 1] frame:
    distance to the nearer side border plus ``bias`` times the height above the bottom edge) is the target.
    """

    def __init__(self, env: Any, seed: int = 0, bias: float = 0.5) -> None:
        super().__init__(env, (1.0, float(bias), 0.0, 0.0, 1.0, 1.0, 0.0))


class Hopper:
    """A Perturbation-v1 feedback policy of six numbers ``theta`` (``Hopper.PARAMS``) for the coverage objective:
    it waits until the team has settled (no obstacle in the space, every robot slower than ``settle`` of its top
    speed); then, if the team's H/bound (the observation's) is above ``accept`` and the episode is not past
    ``latest`` of its length, it shakes the team: for ``burst`` decision steps an obstacle enters at each step
    with probability ``rate``, large with probability ``large`` (else small), at a random free x (all from its
    generator, ``reset(seed)``). Then it waits for the team to settle again and looks.

    Why this shape: from a converged team a perturbation is a basin hop (``examples/basins.py``): the team comes
    to rest at one of a few resting costs, and which one is a lottery in the program's details; a long shake
    forgets the start and tends to end low (as annealing does), and a policy that can look at where the team came
    to rest can stop there when it is low and shake again when it is high (an optimal-stopping rule). Both need
    episodes with room (each shake takes its burst, an obstacle's crossing, ~19 s, and the settling after).
    ``examples/train_perturber.py --family hopper`` learns ``theta`` with CMA-ES from all zeros; each number maps
    onto its range as ``_values`` says. It asks the task of the env it was made with where an entry fits
    (``entry_fits``): make it with the env it plays in, ``Hopper(env, theta)``.
    """

    PARAMS = ("accept", "settle", "burst", "rate", "large", "latest")

    def __init__(self, env: Any, theta: Sequence[float] = (0.0,) * 6, seed: int = 0) -> None:
        self.task = env.unwrapped.task
        self.theta = numbers_of(theta, self.PARAMS, "Hopper")
        self.accept, self.settle, self.burst, self.rate, self.large, self.latest = self._values(self.theta)
        self.reset(seed)

    @staticmethod
    def _values(theta: np.ndarray) -> tuple[float, float, int, float, float, float]:
        """theta (CMA-ES's numbers, ~[-3, 3]) -> accept H/bound 1.075 + 0.005 theta (the resting costs of the
        12 robots lie in 1.06-1.09), settle 0.05 e^(theta/2) of the top speed, burst 16 e^(0.6 theta) steps (at
        least 1: 3-97 over [-3, 3]), rate and large the logistic of theta (1/2 at 0), latest 0.6 + 0.1 theta of the
        episode."""
        a, s, b, r, z, late = theta
        logistic = lambda x: float(1 / (1 + np.exp(-x)))  # noqa: E731
        return (1.075 + 0.005 * a, 0.05 * float(np.exp(s / 2)), max(1, int(round(16 * np.exp(0.6 * b)))),
                logistic(r), logistic(z), float(np.clip(0.6 + 0.1 * late, 0, 1)))

    def reset(self, seed: int = 0) -> None:
        self.rng = np.random.default_rng(seed)
        self.left = 0  # decision steps of the running shake
        self.shakes = 0

    def settled(self, obs: np.ndarray) -> bool:
        """No obstacle in the space and every robot slower than ``settle`` of its top speed."""
        L = self.task.layout
        robots = np.asarray(obs[L.robots], dtype=float).reshape(-1, 4)
        active = np.asarray(obs[L.obstacles], dtype=float).reshape(-1, 4)[:, 3] > 0
        return not active.any() and float(np.hypot(robots[:, 2], robots[:, 3]).max()) < self.settle

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        t, L = self.task, self.task.layout
        action = np.array([-1.0, 0.0, -1.0], dtype=np.float32)
        if self.left == 0 and 1 - float(obs[L.time_left]) < self.latest and float(obs[L.ratio]) > self.accept \
                and self.settled(obs):
            self.left, self.shakes = self.burst, self.shakes + 1
        if self.left > 0:
            self.left -= 1
            if self.rng.random() < self.rate:
                large = self.rng.random() < self.large
                action[0], action[1] = 1.0, free_entry(t, obs, self.rng, t.r_large if large else t.r_small)
                action[2] = 1.0 if large else -1.0
        return action


def episode(env: Any, policy: Any, seed: int, options: dict | None = None,
            policy_seed: int | None = None) -> dict[str, float]:
    """Run one episode (``options`` go to ``reset``; the policy is reset to ``policy_seed``, default the episode's
    ``seed``); return its return, final H / bound, collisions, steps and, from Perturbation-v1, the final
    advantage over the twin and the smallest clearance."""
    obs, _ = env.reset(seed=seed, options=options)
    policy.reset(seed if policy_seed is None else policy_seed)
    total, steps, info = 0.0, 0, {}
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if terminated or truncated:
            break
    out = {"return": total, "final_ratio": float(info["coverage_ratio"]), "collisions": float(info["collisions"]),
           "steps": steps}
    for key in ("coverage_advantage", "clearance", "twin_coverage_ratio"):
        if key in info:
            out[key] = float(info[key])
    return out
