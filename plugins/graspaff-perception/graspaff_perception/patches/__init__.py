"""``regions=patches``: the target object's grasp patches from the scene point cloud.

Following the paper (Sec. IV-B), on the head camera's cloud, one module per job:

1. :mod:`.segment`: the target's points, found in the cloud (or taken from the simulator's
   mask with ``segment.use_sim_mask``), and the height of the support under it.
2. :mod:`.decompose`: the points, down-sampled, split into patches on the point graph.
3. :mod:`.features`: the object's canonical frame, and the shape-context features of every
   patch and every point read in it.
4. :mod:`.models`: the region models (patch SVM, point-wise refiner, context model) and every
   point's label from them, averaged over ``models.draws`` down-samplings.
5. :mod:`.cleanup`: strays, islands and boundaries cleaned up; the regions reported.

:class:`Patches` (:mod:`.stage`) runs them in turn; :class:`PatchesConfig` (:mod:`.config`)
has a section per job.
"""

from graspaff_perception.patches.config import PatchesConfig
from graspaff_perception.patches.stage import Patches

__all__ = ["Patches", "PatchesConfig"]
