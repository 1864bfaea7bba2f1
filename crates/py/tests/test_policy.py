"""A trained policy out of the program: `rpsa export` (safetensors, ONNX) and
`rpsa.load_run(d).policy(name)` give the actions `rpsa eval` took, over
recorded episodes."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import onnxruntime as ort
import pytest

import rpsa
from conftest import rpsa_bin

# Tolerance of an exported model (float32 throughout) against `rpsa eval`
# (float32 network, float64 rescaling).
TOL = 1e-6


def cli(*args: str) -> subprocess.CompletedProcess:
    p = subprocess.run([rpsa_bin(), *args], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    return p


def cli_fails(*args: str) -> str:
    p = subprocess.run([rpsa_bin(), *args], capture_output=True, text=True,
                       env={**os.environ, "RUST_BACKTRACE": "0"})
    assert p.returncode != 0, p.stdout
    assert "panicked" not in p.stderr, p.stderr
    return p.stderr


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """A hybrid on Pendulum (es_mean and sac, 32-32 SAC) and R1-ES alone on
    Hopper-v5 (11 observations, 3 actions, 256-256)."""
    root = tmp_path_factory.mktemp("policy_runs")
    hybrid, hopper = root / "hybrid", root / "hopper"
    cli("train", "--algo", "rpsa-rl", "--env", "Pendulum-v1", "--steps", "2000", "--seed", "4",
        "--threads", "1", "--set", "eval.every_steps=1000", "--set", "eval.episodes=2",
        "--set", "eval.select_episodes=1", "--set", "sac.hidden=[32, 32]",
        "--set", "sac.batch_size=32", "--out", str(hybrid), "--quiet")
    cli("train", "--algo", "r1es", "--env", "Hopper-v5", "--steps", "3000", "--seed", "1",
        "--threads", "1", "--set", "eval.every_steps=3000", "--set", "eval.episodes=1",
        "--out", str(hopper), "--quiet")
    return {"hybrid": hybrid, "hopper": hopper}


def recorded(run_dir, policy: str, tmp_path, episodes: int = 2):
    """`rpsa eval --record`: the observations and actions of its episodes."""
    out = tmp_path / f"record_{policy}.json"
    cli("eval", str(run_dir), "--policy", policy, "--episodes", str(episodes),
        "--record", str(out))
    rec = json.loads(out.read_text())
    assert rec["policy"] == policy and len(rec["episodes"]) == episodes
    obs = np.concatenate([np.asarray(e["obs"], dtype=np.float64) for e in rec["episodes"]])
    act = np.concatenate([np.asarray(e["actions"], dtype=np.float64) for e in rec["episodes"]])
    assert obs.shape[0] == act.shape[0] > 100
    return obs, act


CASES = [("hybrid", "es_mean"), ("hybrid", "sac"), ("hopper", "es_mean")]


@pytest.mark.parametrize("run,policy", CASES)
def test_onnx_gives_the_actions_of_rpsa_eval(runs, run, policy, tmp_path):
    obs, act = recorded(runs[run], policy, tmp_path)
    path = tmp_path / "p.onnx"
    cli("export", str(runs[run]), "--policy", policy, "--format", "onnx", "--out", str(path))
    sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
    assert [i.name for i in sess.get_inputs()] == ["obs"]
    got = sess.run(["action"], {"obs": obs.astype(np.float32)})[0]
    assert got.dtype == np.float32 and got.shape == act.shape
    err = np.max(np.abs(got.astype(np.float64) - act))
    assert err <= TOL, err
    meta = sess.get_modelmeta().custom_metadata_map
    assert meta["policy"] == policy and meta["format"] == "rpsa-policy"


@pytest.mark.parametrize("run,policy", CASES)
def test_predict_is_rpsa_eval(runs, run, policy, tmp_path):
    obs, act = recorded(runs[run], policy, tmp_path)
    pi = rpsa.load_run(runs[run], as_frame=False).policy(policy)
    got, state = pi.predict(obs, deterministic=True)
    assert state is None
    # The same code as `rpsa eval`: the same bits.
    np.testing.assert_array_equal(got, act)
    one, _ = pi.predict(obs[5])
    np.testing.assert_array_equal(one, act[5])
    # The safetensors file gives the same policy.
    path = tmp_path / "p.safetensors"
    cli("export", str(runs[run]), "--policy", policy, "--out", str(path))
    back = rpsa.load_policy(path)
    np.testing.assert_array_equal(back.predict(obs)[0], act)
    assert back.metadata["policy"] == policy == pi.name
    assert back.hidden == pi.hidden and back.obs_dim == obs.shape[1]


@pytest.mark.parametrize("run,policy", CASES)
def test_state_dict_is_pytorchs_layout(runs, run, policy, tmp_path):
    """The tensors, used as torch.nn.Linear uses them (x @ W.T + b), in
    float32, give the recorded actions."""
    obs, act = recorded(runs[run], policy, tmp_path)
    pi = rpsa.load_run(runs[run], as_frame=False).policy(policy)
    sd = pi.state_dict()
    assert all(v.dtype == np.float32 for v in sd.values())
    x = obs.astype(np.float32)
    for k in range(len(pi.hidden)):
        x = np.maximum(x @ sd[f"trunk.{k}.weight"].T + sd[f"trunk.{k}.bias"], 0)
    m = x @ sd["mean.weight"].T + sd["mean.bias"]
    lo, hi = pi.action_low, pi.action_high
    a = lo + (np.tanh(m.astype(np.float64)) + 1) / 2 * (hi - lo)
    assert np.max(np.abs(a - act)) <= TOL


@pytest.mark.torch
@pytest.mark.parametrize("run,policy", CASES)
def test_to_torch_gives_the_actions_of_rpsa_eval(runs, run, policy, tmp_path):
    import torch

    obs, act = recorded(runs[run], policy, tmp_path)
    module = rpsa.load_run(runs[run], as_frame=False).policy(policy).to_torch()
    assert isinstance(module, torch.nn.Module)
    with torch.no_grad():
        got = module(torch.from_numpy(obs.astype(np.float32))).numpy()
    err = np.max(np.abs(got.astype(np.float64) - act))
    assert err <= TOL, err


def test_export_writes_the_reported_policy_by_default(runs):
    out = cli("export", str(runs["hybrid"])).stdout
    files = [f for f in os.listdir(runs["hybrid"]) if f.startswith("policy_")]
    assert len(files) == 1 and files[0].endswith(".safetensors"), files
    name = files[0][len("policy_"):-len(".safetensors")]
    assert name in ("es_mean", "sac") and f"({name} policy of rpsa-rl" in out
    assert rpsa.load_run(runs["hybrid"], as_frame=False).policy("reported").name == name
    os.remove(runs["hybrid"] / files[0])


def test_bad_requests_are_named(runs, tmp_path):
    run = rpsa.load_run(runs["hopper"], as_frame=False)
    with pytest.raises(ValueError, match="has no sac actor"):
        run.policy("sac")
    with pytest.raises(ValueError, match="unknown policy 'mean'"):
        run.policy("mean")
    pi = run.policy("es_mean")
    with pytest.raises(ValueError, match="deterministic"):
        pi.predict(np.zeros(11), deterministic=False)
    with pytest.raises(ValueError, match="width 4; this policy takes 11"):
        pi.predict(np.zeros((2, 4)))
    with pytest.raises(ValueError, match="non-finite"):
        pi.predict(np.full(11, np.nan))
    junk = tmp_path / "junk.safetensors"
    junk.write_bytes(b"\x08\x00\x00\x00\x00\x00\x00\x00{}      ")
    with pytest.raises(ValueError, match="junk.safetensors"):
        rpsa.load_policy(junk)
    err = cli_fails("export", str(runs["hopper"]), "--policy", "td3")
    assert "has no td3 actor" in err
    err = cli_fails("export", str(runs["hopper"]), "--format", "pt")
    assert "pt" in err and "onnx" in err
