# Paper Table I, "all+location": every attribute and the scene's location.
name: all_location
attributes: [shape, material, texture, category, location]
