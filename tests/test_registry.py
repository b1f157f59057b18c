"""The registries behind every `kind` and `target`, the result records' round trips, options looked up alone."""

import json

import pytest

from hexdesign.errors import ConfigError
from hexdesign.registry import Registry


def test_a_name_is_accepted_exactly_when_something_is_registered_under_it():
    r = Registry("widget kind")
    r.register("a", 1)

    @r.register("b")
    def build_b():
        return 2

    assert r.get("a") == 1 and r.get("b") is build_b and r.names() == ["a", "b"] and "b" in r and "c" not in r
    with pytest.raises(ConfigError, match=r"^widgets\[0\].kind: must be one of \['a', 'b'\], got 'c'$"):
        r.get("c", "widgets[0].kind")


def test_another_definition_under_a_taken_name_is_refused_and_the_same_one_again_is_not():
    r = Registry("widget kind")

    class Widget:
        pass

    r.register("w", Widget())
    r.register("w", Widget())  # Hydra's plugin scan runs a plugin's module twice: the same definition again
    with pytest.raises(ValueError, match="registered already"):
        r.register("w", 3)


def test_every_built_kind_validates_against_its_registry():
    from hexdesign.bench.run import BENCH_TARGETS
    from hexdesign.optimize.objectives import OBJECTIVES
    from hexdesign.optimize.stages import STAGE_KINDS
    from hexdesign.sim.motor_model import MOTOR_MODELS

    assert STAGE_KINDS.names() == ["sobol", "random", "tpe", "gp", "cmaes"]
    assert OBJECTIVES.names() == ["airframe", "analytic", "fidelity"] and MOTOR_MODELS.names() == ["first_order", "second_order"]
    assert set(BENCH_TARGETS.names()) == {"sim", "repair", "train", "policy", "samplers", "batch", "chaos", "gain"}


def test_an_outcome_survives_its_json_round_trip(tmp_path):
    from hexdesign.optimize.objective import Outcome

    o = Outcome(1.5, True, {"m": 2.0}, {"p": "x"}, {"summary": tmp_path / "s.json"}, curves={"0": [{"epoch": 1}]}, error=None)
    d = json.loads(json.dumps(o.to_dict()))
    back = Outcome.from_dict({**d, "trial_id": 7})  # the ledger's row adds keys of its own
    assert "curves" not in d and back.artifacts == {"summary": str(tmp_path / "s.json")}
    assert (back.value, back.feasible, back.metrics, back.params, back.error, back.interrupted) == (1.5, True, {"m": 2.0}, {"p": "x"}, None, False)


def test_an_evaluation_becomes_the_studys_outcome_with_its_kept_seed_and_stage_scores():
    from hexdesign.evaluation.halving import EvaluationResult
    from hexdesign.optimize.objective import Outcome

    res = EvaluationResult(3.0, 1.0, 0.5, 0.25, True, seeds=[{"seed": 0, "task_performance": [1.0, 3.0], "kept": True},
                                                             {"seed": 1, "task_performance": [0.5], "kept": False}],
                           env_steps=64, curves={"0": []}, policy={"w": 1})
    assert EvaluationResult.from_dict(json.loads(json.dumps(res.to_dict()))) == EvaluationResult(**{**res.__dict__, "curves": {}, "policy": None})
    o = Outcome.from_evaluation(res, {"mass_kg": 0.4}, {"hover_feasible": True})
    assert o.value == 3.0 and o.feasible and o.params == {"hover_feasible": True, "kept_seed": 0} and o.curves == {"0": []}
    assert o.metrics["seed0_stage1"] == 3.0 and o.metrics["seed1_stage0"] == 0.5 and o.metrics["mass_kg"] == 0.4
    assert o.metrics["env_steps"] == 64 and o.metrics["crash_rate"] == 0.25


def test_an_option_is_looked_up_alone_outside_any_app():
    from hexdesign.design.baselines import BaselineDesign
    from hexdesign.options import load_option

    planar = load_option("design", "planar", ["r_m=0.2"])
    assert isinstance(planar, BaselineDesign) and planar.r_m == 0.2 and planar.n_motors == 6
    assert load_option("ppo", "smooth").smooth_temporal_coef == 0.5


def test_a_motor_model_without_a_branch_in_the_warp_kernel_is_refused_when_registered():
    """A motor model is an array step and a branch of the warp step kernel: one without its branch would pass
    validation and fail deep in the simulator (a newcomer's audit found it), so registering it fails, saying why."""
    import re

    from hexdesign.sim import motor_model
    from hexdesign.sim.motor_model import KERNEL_BRANCHES, MotorModel, first_order_step

    kernels = (motor_model.__file__.rsplit("/", 1)[0]) + "/kernels.py"
    assert tuple(re.findall(r"^(MOTOR_[A-Z_]+) = \d+$", open(kernels).read(), re.M)) == KERNEL_BRANCHES
    with pytest.raises(ValueError, match="no branch|has only MOTOR_FIRST_ORDER, MOTOR_SECOND_ORDER; new motor dynamics need a branch"):
        MotorModel(first_order_step, "MOTOR_INSTANT")
    assert MotorModel(first_order_step, "MOTOR_FIRST_ORDER").kernel_branch == "MOTOR_FIRST_ORDER"
