"""The ``semanticRelation`` reasoners (paper Table I): knowledge bases fitted on labelled
worlds that return GA_r, P(affordance, region | attributes, location)."""
