"""graspaff-perception: the perception stages of Ardón et al. 2019 as a graspaff plugin.

* ``perception=cnn`` / ``perception=oracle`` (imageToLabels), :mod:`.cnn`, :mod:`.oracle`
* ``regions=patches`` (regionsFromCloud), :mod:`.patches` (a package, a module per job)
* ``grasp_pose=dominant_plane`` (extractGraspPose), :mod:`.grasp_pose`
* ``task=train_perception``, ``task=eval_perception``, :mod:`.tasks`
"""
