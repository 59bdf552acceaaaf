"""Where a run trains: device names, placement outside the run key, checkpoints that load on any
device, Ray cells that ask for a share of a GPU. The CUDA tests run where there is a GPU."""

import operator
import subprocess
import sys

import pytest
import torch
from torch.utils._python_dispatch import TorchDispatchMode
from torch.utils._pytree import tree_leaves
from torch.utils.weak import WeakIdKeyDictionary

import swarmcomm.learn.trainer as trainer_module
from helpers import client_for
from swarmcomm.learn import TrainConfig, Trainer, budget
from swarmcomm.learn.devices import describe_device, resolve_device
from swarmcomm.learn.models.policy import HistoryPolicy
from swarmcomm.runs import train as runs_train
from swarmcomm.runs.executors import RayExecutor, make_executor
from swarmcomm.runs.registry import ExperimentError, load_sweep, run_key

cuda = pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA GPU")
SMOKE = budget("smoke")


def test_placement_is_not_part_of_the_run_key():
    """The same cell trained on another device is the same cell, and stores written before
    placement existed still match their cells (these keys are from then)."""
    assert load_sweep("smoke").cells[0].key == "62cad3ef9b6f175d"
    assert load_sweep("link-obs", budget_name="paper").cells[0].key == "fb0ca337e7b809c0"
    base = TrainConfig(task="link", protocol="2dsp")
    keys = {
        run_key(base.with_overrides(device=device, rollout_device=rollout))
        for device in ("auto", "cpu", "cuda", "cuda:1")
        for rollout in ("cpu", "cuda")
    }
    assert keys == {run_key(base)}
    assert load_sweep("smoke", device="cuda").cells[0].key == "62cad3ef9b6f175d"


def test_device_names_are_checked():
    for bad in ("gpu", "CUDA", "cuda:", "cuda:x", "", 0):
        with pytest.raises(ValueError, match="device must be"):
            TrainConfig(device=bad)
        with pytest.raises(ValueError, match="device must be"):
            TrainConfig(rollout_device=bad)
    assert resolve_device("cpu") == torch.device("cpu")
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    assert resolve_device("auto").type == expected


@pytest.mark.skipif(torch.cuda.is_available(), reason="a machine without CUDA")
def test_asking_for_cuda_without_it_is_an_error_naming_why(store):
    # `store`: `platform train` records its failed run in a scratch store, not in results/
    with pytest.raises(ValueError, match="CUDA is not available"):
        resolve_device("cuda")
    with pytest.raises(ValueError, match="CUDA is not available"):
        Trainer(TrainConfig(**SMOKE, device="cuda"))
    out = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", "train", "--budget", "smoke", "--device", "cuda"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "CUDA is not available" in out.stderr


def test_a_bad_device_flag_is_a_usage_error():
    out = subprocess.run(
        [sys.executable, "-m", "swarmcomm.cli", "sweep", "smoke", "--device", "gpu", "--dry-run"],
        capture_output=True,
        text=True,
    )
    assert out.returncode == 2 and "device must be auto, cpu, cuda or cuda:N" in out.stderr


def test_experiment_files_place_cells_at_the_top_level(store):
    folder = store / "experiments"
    grid = 'budget = "smoke"\nseeds = 2\n[grid]\nprotocol = ["2d", "1d"]\n'
    (folder / "placed.toml").write_text('device = "cpu"\nrollout_device = "cuda"\n' + grid)
    (folder / "both.toml").write_text('device = "cuda:1"\ninclude = ["placed"]\n')
    (folder / "plain.toml").write_text(grid)

    def placement(sweep):
        return {(c.config.device, c.config.rollout_device) for c in sweep.cells}

    assert placement(load_sweep("plain")) == {("auto", "cpu")}
    assert placement(load_sweep("placed")) == {("cpu", "cuda")}
    assert placement(load_sweep("both")) == {("cuda:1", "cuda")}  # the including file's wins
    assert placement(load_sweep("placed", device="cuda")) == {("cuda", "cuda")}  # --device wins
    keys = {c.key for c in load_sweep("plain").cells}
    assert {c.key for c in load_sweep("placed").cells} == keys

    for text, field in (
        ('[overrides]\ndevice = "cuda"\n' + grid, "overrides.device"),
        (grid + '[arms.fast]\nrollout_device = "cuda"\n', "arms.fast.rollout_device"),
        ('budget = "smoke"\n[grid]\ndevice = ["cpu", "cuda"]\n', "grid.device"),
    ):
        (folder / "bad.toml").write_text(text)
        with pytest.raises(ExperimentError, match=f"{field}' says where cells train"):
            load_sweep("bad")
    (folder / "bad.toml").write_text('device = "gpu"\n' + grid)
    with pytest.raises(ExperimentError, match="field 'device'"):
        load_sweep("bad")


def test_a_run_records_where_it_trained_and_resumes_wherever_asked(store):
    """Placement is a tag, updated when the run resumes (here: with auto, after cpu)."""
    config = TrainConfig(**{**SMOKE, "iterations": 2}, device="cpu")
    run_id = runs_train.train(config)
    client = client_for(store)
    run = client.get_run(run_id)
    assert run.data.tags["device"] == "cpu" and "device" not in run.data.params
    runs_train.resume(run_id, iterations=3, device="auto")
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED"
    assert run.data.tags["device"] == describe_device(resolve_device("auto"))
    assert [m.step for m in client.get_metric_history(run_id, "return_mean")] == [1, 2, 3]


def test_a_loaded_policy_standardizes_its_inputs_as_the_saved_one():
    """The standardization switch is a plain flag (a GPU forward pass never reads a buffer
    back); loading a state dict must set it from the saved statistics."""
    torch.manual_seed(0)
    saved = HistoryPolicy(history=2, pair_dim=6)
    saved.net.set_input_statistics(torch.full((6,), 3.0), torch.full((6,), 0.5), clip=5.0)
    loaded = HistoryPolicy(history=2, pair_dim=6)
    loaded.load_state_dict(saved.state_dict())
    windows = torch.randn(7, 2, 6)
    assert loaded.net.standardizing
    torch.testing.assert_close(loaded.mean_action(windows), saved.mean_action(windows))
    raw = HistoryPolicy(history=2, pair_dim=6)
    loaded.load_state_dict(raw.state_dict())
    assert not loaded.net.standardizing


def test_local_workers_share_the_gpus_and_ray_cells_ask_for_a_share():
    with pytest.raises(ValueError, match="for --backend ray"):
        make_executor("local", gpus_per_cell=0.5)
    with pytest.raises(ValueError, match=r"in \[0, 1\]"):
        RayExecutor(gpus_per_cell=2.0)


@pytest.mark.slow
def test_ray_cells_with_a_share_of_a_gpu_fit_the_cluster_and_train(store, monkeypatch):
    """A real local Ray that declares one GPU: cells asking for half a GPU run two at a time
    (Ray shows each its GPU; without CUDA they train on the CPU, as ``auto`` says)."""
    monkeypatch.setenv("RAY_AUTH_MODE", "disabled")
    import ray

    from swarmcomm.runs.sweep import run_sweep

    (store / "experiments" / "tiny.toml").write_text(
        'budget = "smoke"\nseeds = 2\n[grid]\ntask = ["edge"]\nprotocol = ["2d"]\n'
    )
    ray.init(num_cpus=3, num_gpus=1, include_dashboard=False, log_to_driver=False)
    try:
        assert RayExecutor(gpus_per_cell=0.25).max_workers == 3  # the CPUs bound it
        executor = RayExecutor(gpus_per_cell=0.5)
        assert executor.max_workers == 2  # the GPU bounds it
        counts = run_sweep(load_sweep("tiny"), executor)
    finally:
        ray.shutdown()
    assert counts["finished"] == 2


aten = torch.ops.aten
CPU = torch.device("cpu")
_COMPARISONS = {
    aten.lt.Scalar: operator.lt,
    aten.le.Scalar: operator.le,
    aten.gt.Scalar: operator.gt,
    aten.ge.Scalar: operator.ge,
    aten.eq.Scalar: operator.eq,
    aten.ne.Scalar: operator.ne,
}


class StandInDevice(TorchDispatchMode):
    """Torch code run as if ``meta`` tensors were on a GPU, on a machine without one.

    A meta tensor holds no data, and an op that mixes one with a CPU tensor (other than a 0-dim
    scalar) fails, as it would on CUDA. Every time the host would wait for the device is
    counted in ``waits``: a scalar read (``float()``, a branch on a tensor) or a copy to the
    CPU. Reads are answered as if every device value were 1.0 (so ``r < 1e-10`` is false and
    ``x > 0`` true); copies to the CPU are tensors of ones.
    """

    def __init__(self) -> None:
        super().__init__()
        self.waits = 0
        self._truths = WeakIdKeyDictionary()  # device bools from comparisons -> their value

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        kwargs = kwargs or {}
        source = args[1] if func is aten.copy_.default else args[0]
        on_device = isinstance(source, torch.Tensor) and source.is_meta
        if on_device and func is aten._local_scalar_dense.default:
            self.waits += 1
            return self._truths.get(source, True) if source.dtype == torch.bool else 1.0
        if on_device and func is aten._to_copy.default and kwargs.get("device") == CPU:
            self.waits += 1
            return torch.ones(source.shape, dtype=kwargs.get("dtype") or source.dtype)
        if on_device and func is aten.copy_.default and not args[0].is_meta:
            self.waits += 1
            return args[0].fill_(1.0)
        out = func(*args, **kwargs)
        if on_device and func in _COMPARISONS:
            self._truths[out] = _COMPARISONS[func](1.0, args[1])
        return out


@pytest.fixture
def stand_in_gpu(monkeypatch):
    """The trainer resolves ``cuda`` to the stand-in device (``meta``, see `StandInDevice`)."""
    resolve = trainer_module.resolve_device
    monkeypatch.setattr(
        trainer_module,
        "resolve_device",
        lambda name: torch.device("meta") if name.startswith("cuda") else resolve(name),
    )


def _update_on_stand_in(**overrides) -> tuple[Trainer, StandInDevice]:
    """A CPU rollout, then one update by a trainer whose ``device`` (``cuda``) is the
    stand-in; the mode's ``waits`` count the update's alone."""
    config = TrainConfig(**{**SMOKE, "task": "edge", "protocol": "2d", **overrides})
    rollout = Trainer(config.with_overrides(rollout_device="cpu")).collect()
    with StandInDevice() as device:
        trainer = Trainer(config.with_overrides(device="cuda"))
        device.waits = 0
        trainer.update(rollout)
    return trainer, device


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"obs_norm": True},
        {"task": "link", "protocol": "2dsp", "critic": "central"},
        {"rollout_device": "cuda"},
    ],
    ids=["edge", "obs-norm", "central-critic", "acting-on-the-device"],
)
@pytest.mark.usefixtures("stand_in_gpu")
def test_the_update_creates_its_tensors_on_the_learners_device(overrides):
    """Without a GPU: every tensor the update combines with the device's is the device's
    (a CPU one would fail here), and the networks stay there."""
    trainer, _ = _update_on_stand_in(**overrides)
    assert {p.device.type for p in trainer.policy.parameters()} == {"meta"}
    assert {p.device.type for p in trainer.value.parameters()} == {"meta"}
    acting_device = "meta" if overrides.get("rollout_device") else "cpu"
    assert {p.device.type for p in trainer.actor.parameters()} == {acting_device}


@pytest.mark.usefixtures("stand_in_gpu")
def test_the_host_waits_for_the_device_a_fixed_number_of_times_per_update():
    """Not once per step, sample, minibatch or forward pass: about one wait per
    conjugate-gradient iteration and line-search step, plus one per tensor that refreshes the
    acting copy on the CPU."""
    _, base = _update_on_stand_in()
    _, more = _update_on_stand_in(value_epochs=8, value_minibatch=100, episode_steps=80)
    assert more.waits == base.waits
    trainer, on_device = _update_on_stand_in(rollout_device="cuda")
    refresh = len(trainer.policy.state_dict())
    assert base.waits == on_device.waits + refresh
    config = trainer.config
    assert on_device.waits <= config.cg_iters + config.line_search_steps + 10


@pytest.mark.usefixtures("stand_in_gpu")
def test_acting_on_the_device_waits_once_per_control_step():
    """The mean actions come back once per step (and the std once per round of episodes);
    the noise and the simulation stay on the CPU."""
    config = TrainConfig(**SMOKE, device="cuda", rollout_device="cuda")
    with StandInDevice() as device:
        trainer = Trainer(config)
        device.waits = 0
        (rollout,) = trainer.collect()
    rounds = config.episodes_per_iter // config.n_envs
    assert device.waits == rounds * (config.episode_steps + 1)
    assert rollout.actions.shape == (config.episode_steps, config.n_envs, config.n_agents, 2)


@pytest.mark.usefixtures("stand_in_gpu")
def test_a_cpu_checkpoint_continues_on_the_device_and_saves_back_to_the_cpu():
    """Resuming a CPU run on a GPU: weights, Adam's moments and the input statistics move to
    the device; what the device run saves holds CPU tensors only."""
    config = TrainConfig(**SMOKE, obs_norm=True, device="cpu")
    on_cpu = Trainer(config)
    on_cpu.iterate()
    rollout = on_cpu.collect()
    with StandInDevice():
        on_device = Trainer(config.with_overrides(device="cuda"))
        on_device.load_state_dict(on_cpu.state_dict())
        on_device.update(rollout)
        state = on_device.state_dict()
    moments = tree_leaves(on_device.optimizer.state_dict()["state"])  # every leaf a tensor
    assert moments and {t.device.type for t in moments if t.dim() > 0} == {"meta"}
    assert on_device.input_moments.mean.is_meta
    assert state["iteration"] == 1
    tensors = [leaf for leaf in tree_leaves(state) if isinstance(leaf, torch.Tensor)]
    assert {t.device.type for t in tensors} == {"cpu"}


@cuda
def test_training_on_cuda_keeps_the_trust_region_and_checkpoints_on_the_cpu():
    config = TrainConfig(**SMOKE, device="cuda")
    trainer = Trainer(config)
    assert trainer.actor is not trainer.policy  # collection acts on the CPU by default
    for _ in range(2):
        metrics = trainer.iterate()
        assert metrics["kl"] <= config.max_kl
    assert all(p.device.type == "cuda" for p in trainer.policy.parameters())
    for name, value in trainer.actor.state_dict().items():  # the acting copy follows the policy
        torch.testing.assert_close(value, trainer.policy.state_dict()[name].cpu())
    state = trainer.state_dict()
    tensors = [*state["policy"].values(), *state["value"].values()]
    assert all(t.device.type == "cpu" for t in tensors)
    on_cpu = Trainer(config.with_overrides(device="cpu"))
    on_cpu.load_state_dict(state)
    assert on_cpu.iterate()["kl"] <= config.max_kl


@cuda
def test_cuda_and_cpu_start_from_the_same_policy_and_noise():
    """Same seed, same initial weights and exploration noise: the first batches agree."""
    torch.backends.cuda.matmul.allow_tf32 = False
    on_gpu = Trainer(TrainConfig(**SMOKE, device="cuda", rollout_device="cuda"))
    on_cpu = Trainer(TrainConfig(**SMOKE, device="cpu"))
    assert on_gpu.actor is on_gpu.policy
    (gpu_rollout,), (cpu_rollout,) = on_gpu.collect(), on_cpu.collect()
    torch.testing.assert_close(
        torch.from_numpy(gpu_rollout.actions[0]), torch.from_numpy(cpu_rollout.actions[0])
    )


@cuda
def test_a_run_begun_on_a_gpu_resumes_on_the_cpu(store):
    run_id = runs_train.train(TrainConfig(**{**SMOKE, "iterations": 2}, device="cuda"))
    client = client_for(store)
    assert client.get_run(run_id).data.tags["device"].startswith("cuda:0")
    runs_train.resume(run_id, iterations=4, device="cpu")
    run = client.get_run(run_id)
    assert run.info.status == "FINISHED" and run.data.tags["device"] == "cpu"
    assert [m.step for m in client.get_metric_history(run_id, "return_mean")] == [1, 2, 3, 4]
