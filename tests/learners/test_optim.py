"""The learners' Adam: torch's update bit for bit, and no ``torch._dynamo`` import."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import torch

from rarl_safe.learners.common.optim import Adam


def _net(seed: int) -> torch.nn.Module:
    gen = torch.Generator().manual_seed(seed)
    net = torch.nn.Sequential(torch.nn.Linear(5, 16), torch.nn.Tanh(), torch.nn.Linear(16, 2))
    with torch.no_grad():
        for p in net.parameters():
            p.copy_(torch.randn(p.shape, generator=gen))
    return net


def _train(net: torch.nn.Module, opt: torch.optim.Optimizer, steps: int) -> None:
    gen = torch.Generator().manual_seed(1)
    for _ in range(steps):
        x = torch.randn(8, 5, generator=gen)
        opt.zero_grad()
        net(x).pow(2).sum().backward()
        opt.step()


def test_adam_matches_torch_bit_for_bit_through_a_state_dict_round_trip() -> None:
    ours, ref = _net(0), _net(0)
    opt = Adam(ours.parameters(), lr=3e-3, eps=1e-5)
    ref_opt = torch.optim.Adam(ref.parameters(), lr=3e-3, eps=1e-5)
    _train(ours, opt, 4)
    _train(ref, ref_opt, 4)
    state = opt.state_dict()
    again = _net(0)
    again.load_state_dict(ours.state_dict())
    opt2 = Adam(again.parameters(), lr=3e-3, eps=1e-5)
    opt2.load_state_dict(state)
    _train(again, opt2, 3)
    _train(ref, ref_opt, 3)
    for a, b in zip(again.parameters(), ref.parameters(), strict=True):
        assert torch.equal(a, b)
    for k, st in opt2.state_dict()["state"].items():
        ref_st = ref_opt.state_dict()["state"][k]
        assert torch.equal(st["exp_avg"], ref_st["exp_avg"])
        assert torch.equal(st["exp_avg_sq"], ref_st["exp_avg_sq"])
        assert torch.equal(st["step"], ref_st["step"])


def test_training_updates_do_not_import_torch_dynamo() -> None:
    code = textwrap.dedent("""
        import sys
        from pathlib import Path
        import tempfile
        from rarl_safe.learners import METHODS
        from rarl_safe.learners.registry import method_module
        from rarl_safe.learners.run import RunSpec, Trainer
        from rarl_safe.learners.toy import TOY_SCENARIO
        with tempfile.TemporaryDirectory() as tmp:
            for m in METHODS:
                over = dict(getattr(method_module(m), "TOY_OVERRIDES", {}))
                spec = RunSpec(method=m, scenario=TOY_SCENARIO, demand="medium", shield=False,
                               seed=3, total_env_steps=300, eval_every_steps=10**6,
                               eval_episodes=1, config_overrides=over)
                tr = Trainer(spec, Path(tmp) / m, None)
                tr.train()
                assert tr.st.updates > 0, m
                tr.checkpoint()
                tr.close()
        print("torch._dynamo" in sys.modules)
    """)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, timeout=600)
    assert out.stdout.strip().splitlines()[-1] == "False", out.stdout + out.stderr
