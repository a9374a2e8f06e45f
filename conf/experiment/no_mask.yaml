# @package _global_
# Perception without the simulator's segmentation mask, as on a robot (the default): the
# CNN's crop and the grasp regions both come from the target found in the point cloud (support
# plane, clusters joined into objects, the one nearest the optical axis).  This preset also
# hands the regions' tuned settings to the crop's segmentation:
#   graspaff experiment=no_mask regions.segment.group_gap_m=0.03 +reasoner=mln +scene=office
perception:
  use_sim_mask: false
  mask_fallback: cloud
  segmentation: ${regions} # the crop's target found as regions=patches finds it

regions:
  segment:
    use_sim_mask: false
