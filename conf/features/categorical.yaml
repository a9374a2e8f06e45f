# Paper Table I, "categorical": the object's category alone.
name: categorical
attributes: [category]
