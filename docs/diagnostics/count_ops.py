"""Count the tensor operators of one minibatch update step and of one rollout (eager, CPU profiler).
On a GPU each is at least one kernel launch, and with 64-wide networks the launches, not the arithmetic,
set the epoch time; run it on two checkouts to compare (BENCHMARKS.md, training throughput).

Usage (repo root): PYTHONPATH=. python docs/diagnostics/count_ops.py [native|torchrl]   (ppo.loss_impl)
"""
import sys

import torch
from torch.profiler import ProfilerActivity, profile

from hexdesign.design.build import build_airframe
from tests.conftest import compose_obj
from tests.rlutil import synthetic_rollout, tiny_cfg, tiny_trainer

# operators that only make views or metadata: no kernel
NO_KERNEL = {"empty", "empty_like", "empty_strided", "view", "reshape", "_unsafe_view", "as_strided", "select", "slice",
             "expand", "transpose", "t", "permute", "unsqueeze", "squeeze", "alias", "detach", "split", "unbind",
             "resolve_conj", "resolve_neg", "lift_fresh", "result_type"}


def _cpu_only(event) -> bool:
    """Work the CPU does that a GPU does not launch: wrapping a Python scalar into a tensor (to / _to_copy)
    and the zero-fill before a CPU reduction."""
    if event.name == "aten::fill_" and event.cpu_parent is not None and event.cpu_parent.name in ("aten::sum", "aten::mean"):
        return True
    while event is not None:
        if event.name in ("aten::to", "aten::_to_copy"):
            return True
        event = event.cpu_parent
    return False


def kernel_ops(prof) -> int:
    """Leaf aten operators (those that call no other operator), views and CPU-only work excluded."""
    events = [e for e in prof.events() if e.name.startswith("aten::")]
    parents = {id(e.cpu_parent) for e in events if e.cpu_parent is not None}
    return sum(1 for e in events if id(e) not in parents and e.name[6:] not in NO_KERNEL and not _cpu_only(e))


def main() -> None:
    af = build_airframe(compose_obj("inspect", ["design=planar"]).design, compose_obj("inspect").airframe).airframe
    # one pass of one minibatch: the count is one minibatch step plus the update's per-epoch work
    cfg = tiny_cfg(envs_per_seed=64, horizon=16, minibatch_size=1024, update_epochs=1, hidden=[64, 64, 64],
                   loss_impl=sys.argv[1] if len(sys.argv) > 1 else "native")
    trainer = tiny_trainer(af, [0, 1, 2, 3], cfg)
    ro = synthetic_rollout(4, 64, 16, 6, torch.Generator().manual_seed(0))
    trainer.update(ro)
    trainer.rollout()  # warm-up
    with profile(activities=[ProfilerActivity.CPU]) as p:
        trainer.update(ro)
    print(f"update, one minibatch step ({cfg.loss_impl} loss): {kernel_ops(p)} operators")
    with profile(activities=[ProfilerActivity.CPU]) as p:
        trainer.rollout()
    print(f"rollout, {cfg.horizon} control steps + GAE: {kernel_ops(p)} operators")


if __name__ == "__main__":
    main()
