"""graspaff-sapien: the simulated world of graspaff (scenes, objects, PR2/Panda, sendToRobot)."""

__version__ = "0.1.0"
