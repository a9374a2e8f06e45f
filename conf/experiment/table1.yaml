# @package _global_
# Paper Table I: zero-shot affordance AUC of the four knowledge bases on three feature sets,
# on the authors' data.  Run as a multirun:
#   graspaff -m experiment=table1 [dataset.path=DIR]
# The combined table (reasoners x feature sets) is written into the sweep dir at the end.
defaults:
  - override /task: zero_shot

dataset:
  path: ${oc.env:GRASPAFF_ARDON2019,../shared/datasets/ardon2019}
seeds: [0, 1, 2, 3, 4]

hydra:
  sweeper:
    params:
      +reasoner: mln,l1_logistic,decision_tree,svm_kb
      features: visual,categorical,all_location
