"""Replay: an episode of a run's policy (its mean actions) as an animation, with its rewards."""

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st
from pickers import client, pick_run, tracking_uri

from swarmcomm.analysis import checkpoint_names, checkpoint_policy

ROBOTS = [None, 5, 10, 20, 40, 100]  # None: the swarm size the run trained with


@st.cache_data(show_spinner="Playing an episode ...")
def replay(
    uri: str, run_id: str, checkpoint: str, seed: int, every: int, robots: int | None
) -> tuple[bytes, list[float], int]:
    """One episode of a checkpoint's policy (mean actions) with ``robots`` robots (None: as
    trained, the largest size of a run trained on several): GIF bytes, reward per step and the
    robots."""
    from swarmcomm.env import SwarmEnv  # here, not at the top: the other pages never need it
    from swarmcomm.learn.play import mean_actions, play
    from swarmcomm.render import write_gif

    config, policy = checkpoint_policy(client(uri), run_id, checkpoint)
    # The last frame shows the episode's end, not the next episode's placement.
    n_agents = config.sizes[-1] if robots is None else robots
    env = SwarmEnv(config.env_config(n_envs=1, n_agents=n_agents, seed=seed), auto_reset=False)
    episode = play(env, mean_actions(policy), config.episode_steps, every)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_gif(episode.frames, Path(tmp) / "episode.gif", fps=10)
        return path.read_bytes(), episode.rewards[:, 0].tolist(), n_agents


def show(uri: str) -> None:
    st.header("Replay")
    run_id = pick_run(uri, "replay", key="replay_run")
    if run_id is None:
        return
    names = checkpoint_names(client(uri), run_id)
    if not names:
        st.info("This run has no checkpoint yet.")
        return
    c1, c2, c3, c4 = st.columns(4)
    checkpoint = c1.selectbox("checkpoint", names)
    seed = c2.number_input("episode seed", 0, 10_000, 0)
    robots = c3.selectbox(
        "robots", ROBOTS, format_func=lambda n: "as trained" if n is None else str(n)
    )
    every = c4.slider("render every k-th step", 1, 20, 5)
    try:
        gif, rewards, n_agents = replay(uri, run_id, checkpoint, int(seed), every, robots)
    except ValueError as error:
        st.info(f"Nothing to replay: {error}")
        return
    left, right = st.columns(2)
    left.image(gif, caption=f"the trained policy (mean actions), {n_agents} robots")
    right.caption(f"reward per step (return {np.sum(rewards):.1f})")
    right.line_chart(pd.Series(rewards, name="reward"), height=300)


show(tracking_uri())
