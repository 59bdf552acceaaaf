import numpy as np
import pytest

from swarmcomm.sim import COLIAS, SwarmWorld, random_placement


def test_straight_drive_reaches_colias_top_speed():
    world = SwarmWorld(1, 1)
    world.set_state(np.array([[[0.1, 0.5]]]), np.zeros((1, 1)))
    start = world.positions.copy()
    for _ in range(15):
        world.step(np.ones((1, 1, 2)))
    speed = np.linalg.norm(world.velocities()[0, 0])
    assert abs(speed - COLIAS.top_speed) < 0.01
    assert abs(world.positions[0, 0, 1] - 0.5) < 1e-9  # no drift sideways
    assert world.positions[0, 0, 0] - start[0, 0, 0] > 0.45


def test_opposite_wheels_turn_in_place():
    world = SwarmWorld(1, 1)
    world.set_state(np.array([[[0.5, 0.5]]]), np.zeros((1, 1)))
    for _ in range(3):
        world.step(np.array([[[-1.0, 1.0]]]))
    before = world.angles.copy()
    world.step(np.array([[[-1.0, 1.0]]]))
    turned = (world.angles - before + np.pi) % (2 * np.pi) - np.pi
    assert turned[0, 0] > 0  # right wheel forward: counter-clockwise
    np.testing.assert_allclose(turned[0, 0] / 0.1, COLIAS.top_turn_rate, rtol=0.1)
    np.testing.assert_allclose(world.positions[0, 0], [0.5, 0.5], atol=1e-6)


def max_step_travel(world: SwarmWorld) -> float:
    """How far a robot at top speed moves in one physics sub-step, metres."""
    return COLIAS.top_speed * world.sub_dt


@pytest.mark.parametrize("substeps", [5, 10])
def test_head_on_at_full_force_never_passes_through_or_overlaps_much(substeps):
    """Contacts are found once bodies touch, so the worst overlap is one sub-step of closing."""
    world = SwarmWorld(1, 2, substeps=substeps)
    world.set_state(np.array([[[0.3, 0.5], [0.7, 0.5]]]), np.array([[0.0, np.pi]]))
    min_gap = np.inf
    for _ in range(30):
        world.step(np.ones((1, 2, 2)))
        gap = world.positions[0, 1, 0] - world.positions[0, 0, 0]
        min_gap = min(min_gap, gap)
        assert gap > 0, "robots passed through each other"
    overlap = 2 * COLIAS.radius - min_gap
    assert overlap <= 2 * max_step_travel(world), f"robots overlapped by {overlap * 100:.2f} cm"
    final_gap = world.positions[0, 1, 0] - world.positions[0, 0, 0]
    assert 2 * COLIAS.radius - final_gap < 0.002, "pushing robots keep overlapping"


def test_robots_stay_inside_walls_and_apart_under_random_full_force(rng):
    n_envs, n_agents = 8, 10
    world = SwarmWorld(n_envs, n_agents)
    world.set_state(*random_placement(rng, n_envs, n_agents, 1.0, COLIAS.radius))
    worst_wall, worst_overlap = 0.0, 0.0
    for step in range(200):
        if step % 20 == 0:
            wheels = rng.choice([-1.0, 1.0], size=(n_envs, n_agents, 2))
        world.step(wheels)
        p = world.positions
        worst_wall = max(worst_wall, COLIAS.radius - p.min(), p.max() - (1.0 - COLIAS.radius))
        d = np.linalg.norm(p[:, :, None] - p[:, None], axis=-1)
        d[:, np.arange(n_agents), np.arange(n_agents)] = np.inf
        worst_overlap = max(worst_overlap, 2 * COLIAS.radius - d.min())
    travel = max_step_travel(world)
    assert worst_wall <= travel, f"a robot went {worst_wall * 100:.2f} cm into a wall"
    assert worst_overlap <= 2 * travel, f"robots overlapped by {worst_overlap * 100:.2f} cm"


def test_same_seed_same_trajectory():
    def run():
        rng = np.random.default_rng(7)
        world = SwarmWorld(4, 10)
        world.set_state(*random_placement(rng, 4, 10, 1.0, COLIAS.radius))
        for _ in range(50):
            world.step(rng.uniform(-1, 1, size=(4, 10, 2)))
        return world.positions.copy(), world.angles.copy()

    (p1, a1), (p2, a2) = run(), run()
    np.testing.assert_array_equal(p1, p2)
    np.testing.assert_array_equal(a1, a2)


def test_arenas_are_independent():
    rng = np.random.default_rng(3)
    positions, angles = random_placement(rng, 1, 10, 1.0, COLIAS.radius)
    alone = SwarmWorld(1, 10)
    alone.set_state(positions, angles)
    batch = SwarmWorld(5, 10, arenas_per_space=2)  # three spaces
    batch.set_state(*random_placement(rng, 5, 10, 1.0, COLIAS.radius))
    batch.set_state(positions, angles, env_ids=np.array([2]))
    wheels = rng.uniform(-1, 1, size=(30, 10, 2))
    for w in wheels:
        alone.step(w[None])
        batch_wheels = rng.uniform(-1, 1, size=(5, 10, 2))
        batch_wheels[2] = w
        batch.step(batch_wheels)
    np.testing.assert_allclose(batch.positions[2], alone.positions[0], atol=1e-9)


def test_random_placement_has_no_overlap(rng):
    positions, angles = random_placement(rng, 50, 10, 1.0, COLIAS.radius)
    d = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    d[:, np.arange(10), np.arange(10)] = np.inf
    assert d.min() >= 2 * COLIAS.radius
    assert positions.min() >= COLIAS.radius and positions.max() <= 1 - COLIAS.radius
    assert angles.min() >= -np.pi and angles.max() < np.pi
