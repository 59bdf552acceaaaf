"""Replay: an episode of a trained policy (its mean actions) as an animation, with its rewards.

The policy is a run's checkpoint or a policy file shipped in results/policies/. The address
names what is shown, so a replay can be linked: ``?policy=edge-2d.pt&seed=3`` or
``?sweep=paper&run=RUN_ID&seed=3``. Without a seed, the episode shown is the best of the
first `CANDIDATES` placements by return: a trained swarm at its work, not a placement where
nothing needs to happen.
"""

import tempfile
from pathlib import Path

import numpy as np
import pandas as pd
import streamlit as st
from pickers import client, pick_run, tracking_uri

from swarmcomm.analysis import checkpoint_names, checkpoint_policy
from swarmcomm.runs.paths import policies_dir

ROBOTS = [None, 5, 10, 20, 40, 100]  # None: the swarm size the policy trained with
CANDIDATES = 4  # default episode: the best return of seeds 0 .. CANDIDATES - 1
SOURCES = {"run": "a run in the store", "policy": "a shipped policy file"}


def shipped_policies() -> dict[str, Path]:
    """File name -> path of every policy file in results/policies/."""
    return {path.name: path for path in sorted(policies_dir().glob("*.pt"))}


@st.cache_resource(show_spinner=False)
def load(uri: str, source: tuple[str, str, str]):
    """``(TrainConfig, policy)`` of ``("run", RUN_ID, CHECKPOINT)`` or ``("policy", NAME, "")``,
    read once: the default episode's candidates and the replays all play the same policy."""
    kind, name, checkpoint = source
    if kind == "policy":
        from swarmcomm.runs.policies import load_policy_file

        return load_policy_file(shipped_policies()[name])
    return checkpoint_policy(client(uri), name, checkpoint)


def episode(uri: str, source: tuple[str, str, str], seed: int, robots: int | None, every: int):
    """One episode of the policy's mean actions on placement ``seed`` with ``robots`` robots
    (None: as trained, the largest size of a policy trained on several): the `Episode` (frames
    every ``every`` steps; none for 0) and the robots."""
    from swarmcomm.env import SwarmEnv  # here, not at the top: the other pages never need it
    from swarmcomm.learn.play import mean_actions, play

    config, policy = load(uri, source)
    n_agents = config.sizes[-1] if robots is None else robots
    # The last frame shows the episode's end, not the next episode's placement.
    env = SwarmEnv(config.env_config(n_envs=1, n_agents=n_agents, seed=seed), auto_reset=False)
    return play(env, mean_actions(policy), config.episode_steps, every), n_agents


@st.cache_data(show_spinner="Finding an episode that shows the behaviour ...")
def default_seed(uri: str, source: tuple[str, str, str], robots: int | None) -> int:
    """The placement, of seeds 0 .. `CANDIDATES` - 1, whose episode has the highest return."""
    returns = [episode(uri, source, seed, robots, 0)[0].rewards.sum() for seed in range(CANDIDATES)]
    return int(np.argmax(returns))


@st.cache_data(show_spinner="Playing an episode ...")
def replay(
    uri: str, source: tuple[str, str, str], seed: int, every: int, robots: int | None
) -> tuple[bytes, list[float], int]:
    """GIF bytes, reward per step and robots of one episode (`episode`)."""
    from swarmcomm.render import write_gif

    played, n_agents = episode(uri, source, seed, robots, every)
    with tempfile.TemporaryDirectory() as tmp:
        path = write_gif(played.frames, Path(tmp) / "episode.gif", fps=10)
        return path.read_bytes(), played.rewards[:, 0].tolist(), n_agents


def pick_source(uri: str) -> tuple[str, str, str] | None:
    """What to replay, from the address or the pickers; the address follows the pick."""
    params, files = st.query_params, shipped_policies()
    kinds = list(SOURCES) if files else ["run"]
    asked = "policy" if params.get("policy") in files else "run"
    kind = st.radio(
        "replay", kinds, index=kinds.index(asked), format_func=SOURCES.get, horizontal=True
    )
    if kind == "policy":
        names = list(files)
        index = names.index(params["policy"]) if params.get("policy") in names else 0
        name = st.selectbox("policy file", names, index=index, key="replay_policy")
        _address(policy=name, run=None)
        return "policy", name, ""
    run_id = pick_run(uri, "replay", preferred=params.get("run"), key="replay_run")
    if run_id is None:
        return None
    names = checkpoint_names(client(uri), run_id)
    if not names:
        st.info("This run has no checkpoint yet.")
        return None
    checkpoint = st.selectbox("checkpoint", names)  # newest first: the final policy
    _address(run=run_id, policy=None)
    return "run", run_id, checkpoint


def _address(**values: str | None) -> None:
    for key, value in values.items():
        if value is None:
            st.query_params.pop(key, None)
        elif st.query_params.get(key) != value:
            st.query_params[key] = value


def show(uri: str) -> None:
    st.header("Replay")
    source = pick_source(uri)
    if source is None:
        return
    c1, c2, c3 = st.columns(3)
    robots = c1.selectbox(
        "robots", ROBOTS, format_func=lambda n: "as trained" if n is None else str(n)
    )
    every = c2.slider("render every k-th step", 1, 20, 5)
    key = f"replay_seed:{source}:{robots}"  # a new policy or size starts at its default episode
    try:
        if key not in st.session_state:
            asked = st.query_params.get("seed")
            chosen = int(asked) if asked and asked.isdigit() else None
            st.session_state[key] = (
                chosen if chosen is not None else default_seed(uri, source, robots)
            )
            st.session_state[f"{key}:default"] = chosen is None
        seed = c3.number_input("episode seed", 0, 10_000, key=key, on_change=_picked, args=(key,))
        _address(seed=str(seed))
        gif, rewards, n_agents = replay(uri, source, int(seed), every, robots)
    except ValueError as error:
        st.info(f"Nothing to replay: {error}")
        return
    if st.session_state.get(f"{key}:default"):
        st.caption(
            f"Episode seed {seed}: of the placements 0 to {CANDIDATES - 1}, the one with the "
            "highest return (the default); pick any seed, or the next episode."
        )
    left, right = st.columns(2)
    left.image(gif, caption=f"the trained policy (mean actions), {n_agents} robots")
    right.metric("return of this episode", f"{np.sum(rewards):.1f}")
    right.line_chart(
        pd.Series(rewards, name="reward"), height=260, x_label="step", y_label="reward"
    )
    right.button("next episode", on_click=_next, args=(key,), key="replay_next")


def _next(key: str) -> None:
    st.session_state[key] += 1
    _picked(key)


def _picked(key: str) -> None:
    st.session_state[f"{key}:default"] = False  # a seed of the user's: no longer the default


show(tracking_uri())
