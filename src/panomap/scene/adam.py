"""Adam for the scene model: torch's fused Adam kernel, without ``torch.optim.Optimizer``.

``torch.optim.Optimizer`` imports ``torch._dynamo`` the first time a parameter group is added
(its methods are wrapped to disable the compiler), which costs every `map` about 1.4 s of CPU
for a compiler panomap never uses (benchmarks/speed.py measures `map`). This class calls the
same fused kernel (``torch._fused_adam_``, what ``torch.optim.Adam(fused=True)`` runs) on one
parameter group, and its ``state_dict`` has ``torch.optim.Adam``'s layout, so checkpoints written
by either load into either; tests/test_adam.py holds the two to the same numbers.
"""

from __future__ import annotations

import torch


class FusedAdam:
    """Adam (no weight decay, no amsgrad) over ``params``, one fused kernel per step."""

    def __init__(self, params, lr: float, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8) -> None:
        params = list(params)
        self.param_groups = [{
            "params": params, "lr": float(lr), "betas": (float(betas[0]), float(betas[1])),
            "eps": float(eps), "weight_decay": 0.0, "amsgrad": False, "maximize": False,
            "foreach": None, "capturable": False, "differentiable": False, "fused": True,
            "decoupled_weight_decay": False,
        }]
        self.state: dict[torch.Tensor, dict[str, torch.Tensor]] = {}

    @property
    def _params(self) -> list[torch.Tensor]:
        return self.param_groups[0]["params"]

    def zero_grad(self, set_to_none: bool = True) -> None:
        for p in self._params:
            if set_to_none:
                p.grad = None
            elif p.grad is not None:
                p.grad.zero_()

    @torch.no_grad()
    def step(self) -> None:
        group = self.param_groups[0]
        params = [p for p in self._params if p.grad is not None]
        if not params:
            return
        for p in params:
            if p not in self.state:
                # torch keeps a fused step counter as a float32 tensor on the parameter's device
                self.state[p] = {"step": torch.zeros((), dtype=torch.float32, device=p.device),
                                 "exp_avg": torch.zeros_like(p),
                                 "exp_avg_sq": torch.zeros_like(p)}
        states = [self.state[p] for p in params]
        steps = [s["step"] for s in states]
        torch._foreach_add_(steps, 1)
        beta1, beta2 = group["betas"]
        torch._fused_adam_(params, [p.grad for p in params], [s["exp_avg"] for s in states],
                           [s["exp_avg_sq"] for s in states], [], steps, amsgrad=False,
                           lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0,
                           eps=group["eps"], maximize=False)

    def state_dict(self) -> dict:
        """``torch.optim.Adam``'s layout: per-parameter state keyed by the parameter's index."""
        index = {p: i for i, p in enumerate(self._params)}
        group = {k: v for k, v in self.param_groups[0].items() if k != "params"}
        group["params"] = list(range(len(self._params)))
        return {"state": {index[p]: dict(s) for p, s in self.state.items()},
                "param_groups": [group]}

    def load_state_dict(self, state: dict) -> None:
        groups = state["param_groups"]
        if len(groups) != 1 or len(groups[0]["params"]) != len(self._params):
            raise ValueError("the optimiser state does not match the model's parameters")
        for key in ("lr", "betas", "eps"):
            if key in groups[0]:
                self.param_groups[0][key] = groups[0][key]
        self.state = {}
        for i, s in state["state"].items():
            if not 0 <= int(i) < len(self._params):
                raise ValueError(f"the optimiser state names parameter {i}, which is not there")
            p = self._params[int(i)]
            # Non-tensors stay as they are, for resume_check.check_optimizer to name.
            self.state[p] = {k: v.to(device=p.device, dtype=torch.float32 if k == "step"
                                     else p.dtype).clone() if torch.is_tensor(v) else v
                             for k, v in s.items()}
