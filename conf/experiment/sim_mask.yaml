# @package _global_
# The simulator's segmentation mask as an oracle: the CNN's crop and the grasp regions take
# the target's pixels from the mask instead of finding the target in the point cloud.  Runs
# record it ("oracle": ["segmentation"]).  Works with any task:
#   graspaff experiment=sim_mask +reasoner=mln +scene=office
perception:
  use_sim_mask: true
  mask_fallback: centre

regions:
  segment:
    use_sim_mask: true
