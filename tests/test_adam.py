"""FusedAdam against torch.optim.Adam(fused=True): the same numbers, the same state layout."""

import pytest
import torch

from panomap.scene.adam import FusedAdam


def _model(seed: int) -> torch.nn.Module:
    torch.manual_seed(seed)
    return torch.nn.Sequential(torch.nn.Linear(5, 7), torch.nn.ReLU(), torch.nn.Linear(7, 2))


def _train(model, opt, steps: int, start: int = 0) -> None:
    for i in range(start, start + steps):
        torch.manual_seed(100 + i)
        x = torch.randn(32, 5)
        loss = model(x).square().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()


def test_same_steps_as_torch_fused_adam():
    ours, ref = _model(0), _model(0)
    _train(ours, FusedAdam(ours.parameters(), lr=1e-2), 6)
    _train(ref, torch.optim.Adam(ref.parameters(), lr=1e-2, fused=True), 6)
    for a, b in zip(ours.parameters(), ref.parameters(), strict=True):
        assert torch.equal(a, b)


@pytest.mark.parametrize("direction", ["ours->torch", "torch->ours"])
def test_state_dicts_load_across(direction):
    """A checkpoint written by either optimiser resumes in the other, to the same numbers."""
    first, second = ((FusedAdam, lambda p: torch.optim.Adam(p, lr=1e-2, fused=True))
                     if direction == "ours->torch"
                     else (lambda p, lr: torch.optim.Adam(p, lr=lr, fused=True), FusedAdam))
    straight = _model(1)
    opt = FusedAdam(straight.parameters(), lr=1e-2)
    _train(straight, opt, 6)

    resumed = _model(1)
    opt_a = first(resumed.parameters(), lr=1e-2)
    _train(resumed, opt_a, 3)
    opt_b = (second(resumed.parameters()) if direction == "ours->torch"
             else second(resumed.parameters(), lr=1e-2))
    opt_b.load_state_dict(opt_a.state_dict())
    _train(resumed, opt_b, 3, start=3)
    for a, b in zip(resumed.parameters(), straight.parameters(), strict=True):
        assert torch.equal(a, b)


def test_state_naming_a_missing_parameter_is_refused():
    model = _model(2)
    opt = FusedAdam(model.parameters(), lr=1e-2)
    _train(model, opt, 1)
    state = opt.state_dict()
    state["state"][99] = state["state"][0]
    with pytest.raises(ValueError, match="parameter 99"):
        FusedAdam(model.parameters(), lr=1e-2).load_state_dict(state)


def test_building_it_does_not_import_the_compiler():
    import subprocess
    import sys

    code = ("import sys, torch; from panomap.scene.adam import FusedAdam; "
            "m = torch.nn.Linear(3, 2); o = FusedAdam(m.parameters(), lr=0.1); "
            "m(torch.randn(4, 3)).sum().backward(); o.step(); "
            "print('torch._dynamo' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"

