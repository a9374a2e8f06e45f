"""graspaff-sapien's hook implementations: scenes, robots, IK, the simulator's grasp planner
(an oracle extractGraspPose), sendToRobot, the episode task."""

from __future__ import annotations

from graspaff.hookspecs import Register, hookimpl


@hookimpl
def register_scenes(register: Register) -> None:
    from graspaff_sapien.scenes import builtin_scenes, make_scene_config, scene_factory

    for spec in builtin_scenes():
        register(spec.name, scene_factory(spec), make_scene_config(spec))


@hookimpl
def register_robots(register: Register) -> None:
    from graspaff_sapien.robots import PandaConfig, PR2Config, panda_spec, pr2_spec

    register("pr2", pr2_spec, PR2Config)
    register("panda", panda_spec, PandaConfig)


@hookimpl
def register_ik_solvers(register: Register) -> None:
    from graspaff_sapien.ik import PlacoIKConfig, make_placo_ik

    register("placo", make_placo_ik, PlacoIKConfig)


@hookimpl
def register_extract_grasp_pose(register: Register) -> None:
    from graspaff_sapien.planner import SimulatorPlanner, SimulatorPlannerConfig

    register("simulator", SimulatorPlanner, SimulatorPlannerConfig)


@hookimpl
def register_send_to_robot(register: Register) -> None:
    from graspaff_sapien.send import DryRunConfig, SapienSendConfig, make_dry_run, make_sapien_send

    register("sapien", make_sapien_send, SapienSendConfig)
    register("dry_run", make_dry_run, DryRunConfig)


@hookimpl
def register_tasks(register: Register) -> None:
    from graspaff_sapien.task import GraspEpisodeConfig, make_grasp_episode

    register("grasp_episode", make_grasp_episode, GraspEpisodeConfig)
