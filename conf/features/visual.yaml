# Paper Table I, "visual": what a camera sees of the object itself.
name: visual
attributes: [shape, material, texture]
