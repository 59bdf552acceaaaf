"""swarmcomm against VMAS, the vectorized simulator a swarm researcher would pick instead, in one
process on one core: robot-steps per second of the same swarm, each at its best number of
arenas, and their ratio.

    pip install -e '.[bench]'          # VMAS 1.5.2, only for this script
    python benchmarks/versus_vmas.py [--steps 100] [--rounds 3] [--n-envs 16 256 1024 4096 16384]

The swarm: 10 differential-drive discs of radius 2 cm in a walled 1 m x 1 m box, each observing
an 8 (bearing) x 4 (distance) histogram of its neighbours within 0.2 m, rewarded by the number
of neighbour pairs (the edge task). swarmcomm runs its edge task with the 2d protocol, which
also simulates 9 IR beams per robot and 5 physics sub-steps of pymunk per 0.1 s; the VMAS
scenario uses VMAS's differential-drive dynamics, 5 sub-steps and no IR sensors (less work than
swarmcomm does), with walls of two kinds: 4 colliding wall lines, or VMAS's cheaper world
bounds; the ratio is taken against the faster. swarmcomm's link task with 2dsp
(shortest paths to the points) is timed too, against edge/2d. Random actions, held for 10
steps. The simulators take turns, round after round, so that both see the same load; each
figure is the best of its rounds.
"""

import argparse
import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import math  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

from swarmcomm import make_env  # noqa: E402

N_AGENTS = 10
ARENA = 1.0  # m
RADIUS = 0.02  # m, robot radius
COMM_RADIUS = 0.2  # m
N_BEARING, N_DISTANCE = 8, 4
SUBSTEPS = 5
HOLD = 10  # steps an action is held


def vmas_scenario(walls: str):
    """The VMAS scenario (imported here: VMAS is an optional extra). ``walls``: "lines", four
    colliding wall segments, or "bounds", VMAS's cheaper world bounds (``x_semidim``), which
    stop a robot at the boundary without a contact."""
    from vmas.simulator.core import Agent, Landmark, Line, Sphere, World
    from vmas.simulator.dynamics.diff_drive import DiffDrive
    from vmas.simulator.scenario import BaseScenario
    from vmas.simulator.utils import ScenarioUtils

    class SwarmBox(BaseScenario):
        def make_world(self, batch_dim: int, device: torch.device, **kwargs):
            bound = ARENA / 2 - RADIUS if walls == "bounds" else None
            world = World(
                batch_dim, device, dt=0.1, substeps=SUBSTEPS, x_semidim=bound, y_semidim=bound
            )
            for i in range(N_AGENTS):
                world.add_agent(
                    Agent(
                        name=f"robot_{i}",
                        shape=Sphere(radius=RADIUS),
                        collide=True,
                        u_range=[1.0, 1.0],
                        u_multiplier=[0.35, 20.0],  # top speed m/s, turn rate rad/s
                        dynamics=DiffDrive(world, integration="euler"),
                    )
                )
            for i in range(4 if walls == "lines" else 0):
                world.add_landmark(
                    Landmark(name=f"wall_{i}", collide=True, shape=Line(length=ARENA))
                )
            self._stale = True
            return world

        def reset_world_at(self, env_index: int | None = None):
            half = ARENA / 2
            sides = [((0.0, half), 0.0), ((0.0, -half), 0.0), ((half, 0.0), math.pi / 2)]
            sides.append(((-half, 0.0), math.pi / 2))
            batch = self.world.batch_dim
            device = self.world.device
            for landmark, (pos, rot) in zip(self.world.landmarks, sides, strict=False):
                landmark.set_pos(
                    torch.tensor(pos, device=device).expand(batch, 2), batch_index=None
                )
                landmark.set_rot(torch.full((batch, 1), rot, device=device), batch_index=None)
            bound = half - 2 * RADIUS
            ScenarioUtils.spawn_entities_randomly(
                self.world.agents,
                self.world,
                env_index,
                min_dist_between_entities=2.5 * RADIUS,
                x_bounds=(-bound, bound),
                y_bounds=(-bound, bound),
            )
            self._stale = True

        def _swarm(self):
            """Every robot's histogram ``[B, N, 32]`` and the arena's pair count ``[B]``, once a
            step (VMAS asks for each agent's observation and reward in turn)."""
            if self._stale:
                pos = torch.stack([a.state.pos for a in self.world.agents], dim=1)  # [B, N, 2]
                rot = torch.stack([a.state.rot[:, 0] for a in self.world.agents], dim=1)
                delta = pos[:, None, :, :] - pos[:, :, None, :]  # [B, i, j, 2]: j seen by i
                dist = delta.norm(dim=-1)
                eye = torch.eye(N_AGENTS, dtype=torch.bool, device=pos.device)
                near = (dist < COMM_RADIUS) & ~eye
                bearing = torch.atan2(delta[..., 1], delta[..., 0]) - rot[:, :, None]
                b = ((bearing + math.pi) % (2 * math.pi) / (2 * math.pi) * N_BEARING).long()
                d = (dist / COMM_RADIUS * N_DISTANCE).long().clamp(max=N_DISTANCE - 1)
                cells = N_BEARING * N_DISTANCE
                cell = b.clamp(max=N_BEARING - 1) * N_DISTANCE + d
                counts = torch.zeros(*near.shape[:2], cells + 1, device=pos.device)
                counts.scatter_add_(-1, torch.where(near, cell, cells), near.float())
                self._histograms = counts[..., :-1] / (N_AGENTS - 1)
                self._pairs = near.sum(dim=(1, 2)) / 2
                self._stale = False
            return self._histograms, self._pairs

        def observation(self, agent):
            histograms, _ = self._swarm()
            index = self.world.agents.index(agent)
            return torch.cat([agent.state.vel, histograms[:, index]], dim=-1)

        def reward(self, agent):
            return self._swarm()[1]

        def post_step(self):
            self._stale = True  # the robots moved

    return SwarmBox()


def time_vmas(n_envs: int, steps: int, walls: str) -> float:
    """Robot-steps/s of the VMAS scenario over ``steps`` steps (after a warm-up)."""
    import vmas

    env = vmas.make_env(vmas_scenario(walls), num_envs=n_envs, device="cpu", seed=0)
    env.reset()
    generator = torch.Generator().manual_seed(0)
    actions = torch.rand(8, N_AGENTS, n_envs, 2, generator=generator) * 2 - 1
    for _ in range(HOLD):
        env.step(list(actions[0]))
    start = time.perf_counter()
    for t in range(steps):
        env.step(list(actions[t // HOLD % 8]))
    return steps * n_envs * N_AGENTS / (time.perf_counter() - start)


def time_swarmcomm(task: str, protocol: str, n_envs: int, steps: int) -> float:
    """Robot-steps/s of `SwarmEnv.step` over ``steps`` steps (after a warm-up)."""
    radius = 0.24 if task == "link" else COMM_RADIUS
    env = make_env(task, protocol, 2, n_agents=N_AGENTS, n_envs=n_envs, radius=radius)
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(8, n_envs, N_AGENTS, 2)).astype(np.float32)
    for _ in range(HOLD):
        env.step(actions[0])
    start = time.perf_counter()
    for t in range(steps):
        env.step(actions[t // HOLD % 8])
    return steps * n_envs * N_AGENTS / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100, help="timed steps per measurement")
    parser.add_argument("--rounds", type=int, default=3, help="turns each simulator takes")
    parser.add_argument("--n-envs", type=int, nargs="+", default=[16, 256, 1024, 4096, 16384])
    args = parser.parse_args()
    torch.set_num_threads(1)

    contenders = {
        "swarmcomm edge/2d": lambda n: time_swarmcomm("edge", "2d", n, args.steps),
        "swarmcomm link/2dsp": lambda n: time_swarmcomm("link", "2dsp", n, args.steps),
        "VMAS, wall lines": lambda n: time_vmas(n, args.steps, "lines"),
        "VMAS, world bounds": lambda n: time_vmas(n, args.steps, "bounds"),
    }
    best: dict[str, dict[int, float]] = {name: {} for name in contenders}
    for _ in range(args.rounds):
        for n_envs in args.n_envs:
            for name, measure in contenders.items():
                rate = measure(n_envs)
                best[name][n_envs] = max(best[name].get(n_envs, 0.0), rate)

    print(f"robot-steps/s on one core, best of {args.rounds} rounds of {args.steps} steps")
    print(f"{'':22s}" + "".join(f"{f'n_envs={n}':>14s}" for n in args.n_envs))
    for name, rates in best.items():
        print(f"{name:22s}" + "".join(f"{rates[n]:14,.0f}" for n in args.n_envs))
    peak = {name: max(rates.values()) for name, rates in best.items()}
    edge, link = peak["swarmcomm edge/2d"], peak["swarmcomm link/2dsp"]
    vmas = max(peak["VMAS, wall lines"], peak["VMAS, world bounds"])  # the faster VMAS
    print(f"\nat each one's best number of arenas: swarmcomm edge/2d / VMAS = {edge / vmas:.2f}x")
    print(f"swarmcomm link/2dsp / edge/2d = {link / edge:.2f}x")


if __name__ == "__main__":
    main()
