"""The core modules' type contracts: annotations that resolve and records that cannot change.

Every annotation in these modules is a string until someone asks for it (``from __future__
import annotations``); ``typing.get_type_hints`` -- what documentation tools, dataclass
converters and type-aware callers use -- evaluates them, so an annotation that does not
evaluate (``int & None``, a name that is not imported) is a defect a user would meet there.
The settings and result records are frozen dataclasses: a caller's settings object handed to
the library must not change under it, and a result may be shared between tables.
"""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import typing

import pytest

CORE_MODULES = ("pipeline.data.relations", "pipeline.data.layout", "pipeline.render.exr",
                "pipeline.post.repair", "pipeline.eval.metrics", "pipeline.apps.evaluate",
                "pipeline.refine.losses")

# Records each module promises never to change after construction.
FROZEN = {
    "pipeline.data.relations": ("RelationSettings", "AttributeCutoffs"),
    "pipeline.data.layout": ("LayoutObject", "Layout"),
    "pipeline.render.exr": ("TargetImage",),
    "pipeline.post.repair": ("RepairSettings", "_GraphPlan"),
    "pipeline.eval.metrics": ("MetricSettings", "GraphAccuracy", "AccuracySummary",
                              "DiversityStd", "CollisionResult"),
    "pipeline.apps.evaluate": ("EvaluationSettings", "MethodScores", "EvaluationResult"),
    "pipeline.refine.losses": ("LossTerms",),
}


def _namespace() -> dict:
    """Names the modules annotate with but import only for type checkers."""
    import numpy as np
    import torch
    return {"np": np, "torch": torch, "Tensor": torch.Tensor}


def _annotated(module):
    """(qualified name, object) of each function, method and class the module defines."""
    for name, obj in vars(module).items():
        if getattr(obj, "__module__", None) != module.__name__:
            continue
        if inspect.isfunction(obj):
            yield name, obj
        elif inspect.isclass(obj):
            yield name, obj
            for attr, member in vars(obj).items():
                member = getattr(member, "__func__", member)  # classmethod / staticmethod
                if isinstance(member, property):
                    member = member.fget
                if inspect.isfunction(member):
                    yield f"{name}.{attr}", member


@pytest.mark.parametrize("module_name", CORE_MODULES)
def test_every_annotation_evaluates(module_name):
    module = importlib.import_module(module_name)
    checked = 0
    for qualname, obj in _annotated(module):
        try:
            typing.get_type_hints(obj, globalns=vars(module), localns=_namespace())
        except Exception as exc:  # noqa: BLE001 -- any failure is the defect reported
            pytest.fail(f"{module_name}.{qualname}: annotation does not evaluate ({exc!r})")
        checked += 1
    assert checked > 0


@pytest.mark.parametrize("module_name", CORE_MODULES)
def test_records_are_frozen(module_name):
    module = importlib.import_module(module_name)
    for class_name in FROZEN[module_name]:
        cls = getattr(module, class_name)
        assert dataclasses.is_dataclass(cls), class_name
        assert cls.__dataclass_params__.frozen, f"{module_name}.{class_name} must be frozen"
        field = dataclasses.fields(cls)[0]
        # The generated __setattr__ refuses assignment, on an instance or not.
        with pytest.raises(dataclasses.FrozenInstanceError):
            object.__new__(cls).__setattr__(field.name, None)


def test_a_frozen_settings_object_refuses_assignment():
    from pipeline.apps.evaluate import EvaluationSettings
    from pipeline.data.relations import RelationSettings
    from pipeline.eval.metrics import MetricSettings
    from pipeline.post.repair import RepairSettings
    for settings in (EvaluationSettings(), RelationSettings(), MetricSettings(),
                     RepairSettings()):
        name = dataclasses.fields(settings)[0].name
        with pytest.raises(dataclasses.FrozenInstanceError):
            setattr(settings, name, getattr(settings, name))
