"""A model's stacked parameters moved into one (S, P) tensor, their gradients into another.

The per-run gradient clipping, Adam and per-run learning rate then run as a handful of kernels on
two tensors instead of a few per parameter: on a GPU each of those tiny kernels costs its launch
latency even inside a CUDA graph, and with 17 parameters they were half of an update step's kernels.
The module keeps its own parameters (state_dict, forward and in-place edits are unchanged); their
storage and their `.grad` are column blocks of `data` and `grad`, so an optimizer stepping `param`
moves every module parameter. The trainer fills `grad` with `set_grads` (torch.autograd.grad's
gradients in one copy, instead of a zero-fill and one accumulation kernel per parameter); `backward()`
also works, accumulating into the column blocks in place (autograd warns once that they are not dense).
"""

from __future__ import annotations

import torch
from torch import nn


class FlatParameters:
    def __init__(self, params: list[nn.Parameter], runs: int):
        params = list(params)
        self.data = torch.cat([p.detach().reshape(runs, -1) for p in params], 1)  # (S, P), each run's values in one row
        self.grad = torch.zeros_like(self.data)
        self.param = nn.Parameter(self.data)  # shares data's storage: what the optimizer steps
        self.param.grad = self.grad
        offset = 0
        for p in params:
            n = p[0].numel()
            p.data = self.data[:, offset:offset + n].view(p.shape)
            p.grad = self.grad[:, offset:offset + n].view(p.shape)
            offset += n
        self.params = params
        self.runs = runs

    def set_grads(self, grads: tuple[torch.Tensor, ...]) -> None:
        """Write the gradients of `params` (in their order, e.g. from torch.autograd.grad) into `grad`."""
        torch.cat([g.reshape(self.runs, -1) for g in grads], 1, out=self.grad)

    def zero_grad(self) -> None:
        """Zero in place: a None gradient would let autograd allocate a new one, detached from `grad`."""
        self.grad.zero_()

    def check_views(self) -> None:
        """Raise if something replaced a parameter or its gradient (model.to(), zero_grad(set_to_none=True))."""
        same = lambda t, buf: t is not None and t.untyped_storage().data_ptr() == buf.untyped_storage().data_ptr()
        if not all(same(p, self.data) and same(p.grad, self.grad) for p in self.params):
            raise RuntimeError("a parameter or its gradient left the flat buffers; build FlatParameters after moving the model")
