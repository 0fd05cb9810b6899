"""Config loading: the reference settings, and early errors that name the key."""
from pathlib import Path

import pytest

import cosil_jax as cj
from cosil_jax.core.config import ConfigError, parse_override


def test_reference_settings_load():
    cfg = cj.load_config("configs/car_flag/cosil.yaml")
    assert (cfg.algo.name, cfg.algo.gamma, cfg.algo.actor_lr, cfg.algo.alpha_lr, cfg.algo.Dbar) == (
        "cosil", 0.9, 1e-3, 1e-3, 1.0)
    assert (cfg.network.rnn, cfg.network.rnn_size, cfg.network.head_sizes) == ("gru", 128, (128, 128))
    assert (cfg.train.batch_size, cfg.train.buffer_size, cfg.algo.tau) == (32, 1_000_000, 0.005)
    sac = cj.load_config("configs/car_flag/sac.yaml")
    assert sac.algo.name == "sac" and sac.algo.target_entropy is None


def test_overrides_and_their_parsing():
    cfg = cj.load_config("configs/car_flag/cosil.yaml", {"train.num_envs": 4, "train.eval_every": 4000})
    assert cfg.train.num_envs == 4
    assert parse_override("train.updates_per_step=0.25") == ("train.updates_per_step", 0.25)
    assert parse_override("network.head_sizes=[64, 64]") == ("network.head_sizes", [64, 64])
    with pytest.raises(ConfigError, match="key=value"):
        parse_override("train.num_envs")


@pytest.mark.parametrize("overrides,message", [
    ({"train.batchsize": 3}, r"unknown config key 'train\.batchsize'.*batch_size"),
    ({"optim.lr": 3}, r"unknown config key 'optim'.*env, network, algo, train"),
    ({"train.batch_size": "32"}, r"train\.batch_size must be an integer"),
    ({"train.batch_size": 2.5}, r"train\.batch_size must be an integer"),
    ({"algo.autotune_alpha": 1}, r"algo\.autotune_alpha must be true or false"),
    ({"algo.gamma": "high"}, r"algo\.gamma must be a number"),
    ({"network.head_sizes": 128}, r"network\.head_sizes must be a list"),
    ({"train.batch_size": 0}, r"train\.batch_size must be positive"),
    ({"algo.gamma": 1.5}, r"algo\.gamma must be in \[0, 1\]"),
    ({"network.rnn": "transformer"}, r"network\.rnn must be 'gru', 'lstm' or 'none'"),
    ({"network.matmul_dtype": "float16"}, r"network\.matmul_dtype must be one of float32, bfloat16"),
    ({"algo.name": "ppo2"}, r"unknown algorithm 'ppo2'; valid: adv_on, advisor, bc, bc2sac, bc_sac, cosil, dagger, dpfrl, ppo, sac, td3, vrm"),
    ({"env.name": "cartpole"}, r"unknown environment 'cartpole'; registered: block_picking, bumps_1d, bumps_2d, car_flag"),
    ({"train.updates_per_step": 0.3}, r"whole number"),
    ({"train.eval_every": 1001, "train.num_envs": 2}, r"eval_every \(1001\) must be a multiple"),
    ({"train.total_env_steps": 5000}, r"total_env_steps \(5000\) must be a multiple of train\.eval_every"),
    ({"train.buffer_size": 160}, r"buffer_size \(160\) holds 1 episodes of 160 steps; it must hold at least 2 x num_envs \(2\)"),
    ({"train.buffer_size": 960, "train.num_envs": 4, "train.eval_every": 4000}, r"holds 6 episodes.*at least 2 x num_envs \(8\)"),
    ({"algo.p_bc": 1.5}, r"algo\.p_bc must be in \[0, 1\]"),
    ({"algo.policy_delay": 0}, r"algo\.policy_delay must be >= 1"),
    ({"algo.name": "td3", "env.name": "bumps_1d"},
     r"td3 cannot train bumps_1d, whose actions are discrete: it is defined for continuous actions only.*"
     r"valid for it: adv_on, advisor, bc"),
    ({"algo.name": "vrm", "env.name": "bumps_1d"}, r"vrm cannot train bumps_1d, whose actions are discrete: VRM is SAC "
                                                   r"on a tanh-Gaussian policy"),
    ({"algo.name": "vrm", "algo.model_window": 0}, r"algo.model_window must be >= 1, got 0"),
    ({"env.kwargs": {"reward_requires_zones": True}}, r"car_flag has no option 'reward_requires_zones'; valid: reward_requires_zone"),
    ({"algo.divergence": "tanh"}, r"algo\.divergence must be one of pre_tanh, squashed, got 'tanh'"),
])
def test_bad_values_name_the_key(overrides, message):
    with pytest.raises(ConfigError, match=message):
        cj.load_config("configs/car_flag/cosil.yaml", overrides)


def test_dbar_per_reference_command_and_negative_dbar_is_valid():
    # docs/method.md#cosil: Dbar = -te (continuous) or te (discrete) of the reference's commands.
    expected = {"car_flag": 1.0, "bumps_1d": 1.0, "bumps_2d": 1.0, "lunarlander_p": -1.0, "lunarlander_v": -1.0}
    for domain, dbar in expected.items():
        cfg = cj.load_config(f"configs/{domain}/cosil.yaml")
        assert cfg.algo.Dbar == dbar and cfg.algo.divergence == "pre_tanh", domain
    assert cj.load_config("configs/car_flag/cosil.yaml", {"algo.Dbar": -3.0}).algo.Dbar == -3.0


def test_missing_file_is_a_clear_error(tmp_path):
    with pytest.raises(ConfigError, match="config file not found"):
        cj.load_config(tmp_path / "nope.yaml")


def test_transition_batches_need_a_markovian_network():
    with pytest.raises(cj.ConfigError, match="transitions carry no history, so they need network.rnn: none"):
        cj.load_config("configs/car_flag/sac.yaml", {"train.sample": "transitions"})
    with pytest.raises(cj.ConfigError, match="train.sample must be 'episodes' or 'transitions', got 'steps'"):
        cj.load_config("configs/car_flag/sac.yaml", {"train.sample": "steps"})
    cfg = cj.load_config("configs/lunarlander_expert.yaml", {"train.sample": "transitions"})
    assert (cfg.train.sample, cfg.network.rnn) == ("transitions", "none")


# The paper's main comparison runs on every domain; TD3 on the continuous ones only.
COMPARISON = {"cosil", "bc", "dagger", "sac", "bc2sac", "bc_sac", "advisor"}
CONTINUOUS = {"car_flag", "lunarlander_p", "lunarlander_v", "block_picking"}


def test_every_domain_has_a_loadable_config_for_each_algorithm_of_the_comparison():
    domains = sorted(p.name for p in Path("configs").iterdir() if p.is_dir())
    assert len(domains) == 8, domains
    for domain in domains:
        configs = {p.stem: cj.load_config(p) for p in Path("configs", domain).glob("*.yaml")}
        wanted = COMPARISON | ({"td3"} if domain in CONTINUOUS else set())
        assert wanted <= set(configs), (domain, sorted(wanted - set(configs)))
        for algo, cfg in configs.items():
            assert cfg.algo.name == algo and cfg.env.name == domain, (domain, algo, cfg.env.name)
