# graspaff's primary config.  Run `graspaff --cfg job` to see the composed result.
#
# Choose implementations by name:   graspaff task=zero_shot +reasoner=l1_logistic features=visual
# Sweep them (Hydra multirun):      graspaff -m task=zero_shot +reasoner=mln,l1_logistic
defaults:
  - graspaff_schema           # the structured schema (graspaff/config.py): a mistyped key fails at once
  - task: pipeline            # what to run: pipeline (Algorithm 1), query, zero_shot, ... (task=list shows all)
  - features: all_location    # attributes the reasoner may use: visual, categorical, all_location
  - optional perception: cnn  # imageToLabels   (perception=oracle for ground truth)
  - optional regions: patches # regionsFromCloud
  - select: best              # selectGrasp
  - optional grasp_pose: antipodal  # extractGraspPose (dominant_plane: the paper's)
  - optional robot: pr2       # robot description
  - optional ik: placo        # inverse kinematics
  - optional send: sapien     # sendToRobot (dry_run: plan only)
  - _self_
  - optional experiment: null # presets that patch this config: experiment=NAME

# `reasoner` and `scene` stay out of the defaults list so that `+reasoner=mln` and
# `+scene=office` work; a run that names neither uses these.
default_reasoner: mln
default_scene: office

hydra:
  callbacks:
    combine:
      _target_: graspaff.sweep.CombineResults
