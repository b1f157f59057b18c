"""The study's reference design (`reference_design=planar`), scored once with the study's own protocol."""

from __future__ import annotations


def reference_value(cfg, study, out, tracker=None) -> float | None:
    """Task performance of cfg.reference_design, evaluated once per study and kept in its user attributes;
    None without a reference or on an objective that trains nothing."""
    if cfg.reference_design is None or cfg.objective.kind != "airframe":
        return None
    key = f"reference:{cfg.reference_design}"
    if key not in study.user_attrs:
        from hexdesign.design.build import build_airframe
        from hexdesign.evaluation.halving import AirframeEvaluator
        from hexdesign.optimize.objectives import checkpoint_dir
        from hexdesign.options import load_option

        design = load_option("design", cfg.reference_design)
        built = build_airframe(design, cfg.airframe)
        ckpt = checkpoint_dir(cfg.optimizer, out) / f"reference-{cfg.reference_design}.pt"  # a killed run resumes it
        res = AirframeEvaluator(cfg.task, cfg.motor, cfg.sim, cfg.ppo, cfg.evaluation).evaluate(built.airframe, checkpoint=ckpt)
        ckpt.unlink(missing_ok=True)
        if tracker:  # a child of the study's run, of the trials' schema (stage `reference`)
            from hexdesign.tracking.runs import log_reference

            log_reference(tracker, design, built, res)
        study.set_user_attr(key, res.task_performance)
    return study.user_attrs[key]
