"""graspaff: grasp-affordance reasoning through semantic relations, as a plugin framework."""

__version__ = "0.1.0"
