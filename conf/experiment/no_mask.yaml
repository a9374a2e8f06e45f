# @package _global_
# Perception without the simulator's segmentation mask, as on a robot: the CNN's crop and the
# grasp regions both come from the target found in the point cloud (support plane, clusters
# joined into objects, the one nearest the optical axis).  Works with any task:
#   graspaff experiment=no_mask +reasoner=mln +scene=office
#   graspaff experiment=no_mask task=eval_perception eval.seed=0 eval.n_images=90
perception:
  use_sim_mask: false
  mask_fallback: cloud
  segmentation: ${regions} # the crop's target found as regions=patches finds it

regions:
  use_sim_mask: false
