"""Compare ``regions=patches`` variants on the same rendered frames.

Renders one eval set (the frames of ``graspaff task=eval_perception task.seed=S``, or any plan
seed and instance offset) once and runs every variant on each frame, so that differences are
the variants' own, not the renders'.  A variant is ``NAME=REFINER[:KEY=VALUE,...]``: a
refiner file (empty: the shipped one) and :class:`PatchesConfig` fields to override, by
``SECTION.FIELD`` (a list field's entries joined by ``+``, ``models.more_sets=`` for none)::

    python -m graspaff_perception.compare_regions --eval-seed 0 \\
        shipped= loose=:cleanup.component_max_confidence=0.9 other=/tmp/r.npz --json out.json

Prints the mean 3-D d_h per shape context and its sum for each variant; ``--json`` also
writes the per-class values (atomically).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from graspaff.catalogue import load_catalogue
from graspaff_perception.frames import with_truth
from graspaff_perception.metrics import SHAPE_CONTEXT
from graspaff_perception.patches import Patches, PatchesConfig
from graspaff_perception.svm import atomic_write_text
from graspaff_perception.tasks import CONTEXTS, eval_frames, eval_set, run_regions

KINDS: dict[str, type] = {"int": int, "float": float, "bool": bool, "str": str, "list[str]": list}


def variant_fields() -> dict[str, dataclasses.Field[Any]]:
    """The :class:`PatchesConfig` fields a variant may set, by key: ``SECTION.FIELD`` for a
    section's field, ``FIELD`` for one of its own."""
    out: dict[str, dataclasses.Field[Any]] = {}
    for f in dataclasses.fields(PatchesConfig):
        section = getattr(PatchesConfig(), f.name)
        if dataclasses.is_dataclass(section):
            out.update({f"{f.name}.{g.name}": g for g in dataclasses.fields(section)})
        else:
            out[f.name] = f
    return out


def parse_variant(text: str) -> tuple[str, PatchesConfig]:
    """``NAME=REFINER[:KEY=VALUE,...]`` as a name and its config; a clear error otherwise."""
    name, sep, rest = text.partition("=")
    if not sep or not name:
        raise ValueError(f"variant {text!r}: expected NAME=REFINER[:KEY=VALUE,...]")
    refiner, _, opts = rest.partition(":")
    fields = variant_fields()
    values: dict[str, Any] = {"models.refiner": refiner}
    for item in filter(None, opts.split(",")):
        key, sep, value = item.partition("=")
        if not sep or key not in fields:
            raise ValueError(
                f"variant {name!r}: {item!r} is not KEY=VALUE with a PatchesConfig key "
                "(SECTION.FIELD)"
            )
        kind = KINDS.get(str(fields[key].type))
        if kind is None:
            raise ValueError(f"variant {name!r}: field {key} cannot be set here")
        try:
            if kind is list:  # entries joined by "+"; empty: none
                values[key] = [v for v in value.split("+") if v]
            elif kind is bool:
                if value.lower() not in ("true", "false", "1", "0"):
                    raise ValueError(value)
                values[key] = value.lower() in ("true", "1")
            else:
                values[key] = kind(value)
        except ValueError:
            raise ValueError(
                f"variant {name!r}: field {key} expects {kind.__name__}, got {value!r}"
            ) from None
    config = PatchesConfig()
    for key, value in values.items():
        section, _, field = key.rpartition(".")
        if section:
            part = dataclasses.replace(getattr(config, section), **{field: value})
            setattr(config, section, part)
        else:
            config = dataclasses.replace(config, **{field: value})
    return name, config


def compare(
    variants: Sequence[tuple[str, PatchesConfig]],
    plan_seed: int,
    instance_offset: int,
    n_images: int,
) -> dict[str, Any]:
    """Per variant: mean 3-D d_h per shape context, their sum, and each class's views."""
    from graspaff_perception.train_regions import view_hausdorff

    impls = {name: Patches(config) for name, config in variants}
    errors = {name: impl.model_error for name, impl in impls.items() if impl.model_error}
    if errors:
        raise ValueError("; ".join(f"variant {n}: {e}" for n, e in errors.items()))
    cat = load_catalogue()
    per_ctx: dict[str, dict[str, list[float]]] = {n: {c: [] for c in CONTEXTS} for n in impls}
    per_class: dict[str, dict[str, list[float]]] = {n: {} for n in impls}
    for name, lf in eval_frames(n_images, plan_seed, instance_offset):
        if lf is None:
            continue
        frame = with_truth(lf.frame, lf.truth())
        for variant, impl in impls.items():
            regions, info = run_regions(impl, frame)
            got = view_hausdorff(lf, regions, info)
            if got is not None:
                per_ctx[variant][SHAPE_CONTEXT[cat[name].shape]].append(got[0])
                per_class[variant].setdefault(name, []).append(got[0])
    out: dict[str, Any] = {}
    for variant in impls:
        ctx = {c: float(np.mean(v)) if v else None for c, v in per_ctx[variant].items()}
        out[variant] = {
            "hausdorff": ctx,
            "sum": float(sum(v for v in ctx.values() if v is not None)),
            "per_class": dict(sorted(per_class[variant].items())),
        }
    return out


def main(argv: Sequence[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m graspaff_perception.compare_regions", description=__doc__.split("\n")[0]
    )
    p.add_argument("variants", nargs="+", help="NAME=REFINER[:KEY=VALUE,...]")
    p.add_argument("--eval-seed", type=int, help="the frames of task=eval_perception's seed")
    p.add_argument("--plan-seed", type=int, default=7, help="otherwise: this plan seed")
    p.add_argument("--instance-offset", type=int, default=30_000, help="and instance seeds")
    p.add_argument("--n-images", type=int, default=90)
    p.add_argument("--json", type=Path, help="write the results here")
    args = p.parse_args(argv)
    if args.eval_seed is not None:
        plan_seed, offset = eval_set(args.eval_seed)
    else:
        plan_seed, offset = args.plan_seed, args.instance_offset
    try:
        variants = [parse_variant(v) for v in args.variants]
        result = compare(variants, plan_seed, offset, args.n_images)
    except ValueError as exc:
        p.error(str(exc))
    for variant, r in result.items():
        figures = " ".join(
            f"{c} {v:.3f}" if v is not None else f"{c} -" for c, v in r["hausdorff"].items()
        )
        print(f"{variant}: {figures} sum {r['sum']:.3f}")
    if args.json:
        meta = {"plan_seed": plan_seed, "instance_offset": offset, "n_images": args.n_images}
        atomic_write_text(args.json, json.dumps({**meta, "variants": result}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
