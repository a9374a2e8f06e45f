"""The built-in implementations, registered as a plugin like any third-party one."""

from __future__ import annotations

from graspaff.hookspecs import Register, hookimpl
from graspaff.reasoners.decision_tree import DecisionTree, DecisionTreeConfig
from graspaff.reasoners.l1_logistic import L1Logistic, L1LogisticConfig
from graspaff.reasoners.mln import MLNConfig, MLNReasoner
from graspaff.reasoners.svm_kb import SVMKB, SVMKBConfig
from graspaff.select import BestConfig, BestRegion
from graspaff.tasks.detection import DetectionConfig, DetectionTask
from graspaff.tasks.listing import ListConfig, ListTask
from graspaff.tasks.pipeline import PipelineConfig, PipelineTask
from graspaff.tasks.query import QueryTask, QueryTaskConfig
from graspaff.tasks.robot_trials import RobotTrialsConfig, RobotTrialsTask
from graspaff.tasks.zero_shot import ZeroShotConfig, ZeroShotTask


@hookimpl
def register_select_grasp(register: Register) -> None:
    register("best", BestRegion, BestConfig)


@hookimpl
def register_tasks(register: Register) -> None:
    register("list", ListTask, ListConfig)
    register("pipeline", PipelineTask, PipelineConfig)
    register("zero_shot", ZeroShotTask, ZeroShotConfig)
    register("query", QueryTask, QueryTaskConfig)
    register("robot_trials", RobotTrialsTask, RobotTrialsConfig)
    register("detection", DetectionTask, DetectionConfig)


@hookimpl
def register_semantic_relation(register: Register) -> None:
    register("l1_logistic", L1Logistic, L1LogisticConfig)
    register("decision_tree", DecisionTree, DecisionTreeConfig)
    register("mln", MLNReasoner, MLNConfig)
    register("svm_kb", SVMKB, SVMKBConfig)
