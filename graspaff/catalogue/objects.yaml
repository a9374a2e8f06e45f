# graspaff's own object catalogue: 30 everyday object classes a grasping lab would use.
#
# Attribute values are in the vocabulary of Ardón et al.'s questionnaire data:
#   shape: cube, sphere, cylinder, irregular, elongated
#   material: plastic, rubber, fabric, glass, cardboard, aluminium   (ceramics count as glass)
#   texture: smooth, bumpy, slippery, grainy, fluffy
#   category: work_tool, cleaning_tool, crockery, cooking_tool, electronics
#   location: office, kitchen, diningroom, bedroom, bathroom, livingroom, closet
# The first material and texture listed is the class's most common one.
#
# Grasp regions 1-3 are named per class (1 is the top or working end, 2 the body, 3 the
# handle or bottom end).  `graspable` lists the regions the PR2 gripper (opening <= 9 cm) can
# close on.  Each affordance names the region that serves it and, optionally, the locations
# where the object is used for it (default: all of the class's locations).
# `size_m` is the nominal bounding box (x, y, z) the simulator randomises around.
# `robot_test: true` marks the 16 classes of the robot experiments.

mug:
  shape: cylinder
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: crockery
  locations: [kitchen, diningroom, office]
  size_m: [0.08, 0.08, 0.10]
  regions: {1: rim, 2: body, 3: handle}
  graspable: [1, 2, 3]
  affordances:
    to_contain: {region: 2}
    to_pour: {region: 3, locations: [kitchen, diningroom]}
    to_hand_over: {region: 1}
  robot_test: true

cup:
  shape: cylinder
  materials: [plastic, glass]
  textures: [smooth, slippery]
  category: crockery
  locations: [kitchen, diningroom, bathroom]
  size_m: [0.07, 0.07, 0.09]
  regions: {1: rim, 2: body, 3: base}
  graspable: [1, 2]
  affordances:
    to_contain: {region: 2}
    to_pour: {region: 2, locations: [kitchen, diningroom]}
    to_stack: {region: 1, locations: [kitchen]}
  robot_test: true

bowl:
  shape: sphere
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: crockery
  locations: [kitchen, diningroom]
  size_m: [0.14, 0.14, 0.06]
  regions: {1: rim, 2: wall, 3: base}
  graspable: [1]
  affordances:
    to_contain: {region: 1}
    to_pour: {region: 1}
    to_stack: {region: 1, locations: [kitchen]}
  robot_test: true

bottle:
  shape: cylinder
  materials: [plastic, glass]
  textures: [smooth, slippery]
  category: crockery
  locations: [kitchen, diningroom, office, bedroom]
  size_m: [0.065, 0.065, 0.22]
  regions: {1: neck, 2: body, 3: base}
  graspable: [1, 2]
  affordances:
    to_pour: {region: 1, locations: [kitchen, diningroom]}
    to_contain: {region: 2}
    to_hand_over: {region: 2, locations: [office, bedroom]}
  robot_test: true

knife:
  shape: elongated
  materials: [aluminium, plastic]
  textures: [smooth, slippery]
  category: cooking_tool
  locations: [kitchen, diningroom]
  size_m: [0.22, 0.025, 0.02]
  regions: {1: blade, 2: bolster, 3: handle}
  graspable: [3]
  affordances:
    to_cut: {region: 3}
    to_hand_over: {region: 1}
  robot_test: true

scissors:
  shape: irregular
  materials: [aluminium, plastic]
  textures: [smooth]
  category: work_tool
  locations: [office, kitchen, bedroom]
  size_m: [0.18, 0.07, 0.012]
  regions: {1: blades, 2: pivot, 3: loops}
  graspable: [1, 3]
  affordances:
    to_cut: {region: 3}
    to_hand_over: {region: 1}
  robot_test: true

stapler:
  shape: elongated
  materials: [plastic, aluminium]
  textures: [smooth]
  category: work_tool
  locations: [office]
  size_m: [0.16, 0.04, 0.055]
  regions: {1: head, 2: body, 3: base}
  graspable: [1, 2]
  affordances:
    to_clip: {region: 1}
    to_hand_over: {region: 2}
    to_squeeze: {region: 1}
  robot_test: true

pen:
  shape: elongated
  materials: [plastic, aluminium]
  textures: [smooth]
  category: work_tool
  locations: [office, bedroom, livingroom]
  size_m: [0.14, 0.012, 0.012]
  regions: {1: tip, 2: barrel, 3: cap}
  graspable: [1, 2, 3]
  affordances:
    to_write: {region: 1}
    to_hand_over: {region: 3}
  robot_test: true

book:
  shape: cube
  materials: [cardboard, plastic]
  textures: [smooth, grainy]
  category: work_tool
  locations: [office, bedroom, livingroom]
  size_m: [0.22, 0.15, 0.03]
  regions: {1: top edge, 2: cover, 3: spine}
  graspable: [1, 3]
  affordances:
    to_read: {region: 2}
    to_stack: {region: 3}
    to_hand_over: {region: 1}
  robot_test: true

remote:
  shape: elongated
  materials: [plastic, rubber]
  textures: [bumpy, smooth]
  category: electronics
  locations: [livingroom, bedroom]
  size_m: [0.18, 0.05, 0.025]
  regions: {1: emitter end, 2: keypad, 3: grip end}
  graspable: [1, 2, 3]
  affordances:
    to_squeeze: {region: 2}
    to_hand_over: {region: 3}
  robot_test: true

sponge:
  shape: cube
  materials: [rubber, fabric]
  textures: [bumpy, grainy]
  category: cleaning_tool
  locations: [kitchen, bathroom]
  size_m: [0.10, 0.07, 0.035]
  regions: {1: scrub side, 2: body, 3: soft side}
  graspable: [1, 2, 3]
  affordances:
    to_clean: {region: 2}
    to_squeeze: {region: 2}
    to_shape: {region: 1}
  robot_test: true

brush:
  shape: elongated
  materials: [plastic, rubber]
  textures: [bumpy, grainy]
  category: cleaning_tool
  locations: [bathroom, kitchen, closet]
  size_m: [0.22, 0.05, 0.04]
  regions: {1: bristles, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_clean: {region: 3}
    to_shake: {region: 3}
    to_hand_over: {region: 1}
  robot_test: true

ball:
  shape: sphere
  materials: [rubber, plastic]
  textures: [bumpy, smooth]
  category: work_tool
  locations: [bedroom, livingroom, closet]
  size_m: [0.07, 0.07, 0.07]
  regions: {1: top, 2: equator, 3: bottom}
  graspable: [2]  # the top cap slopes >= 24 deg under the pads: the squeeze pushes the ball out
  affordances:
    to_squeeze: {region: 2}
    to_hand_over: {region: 1}
    to_shape: {region: 2, locations: [bedroom]}
  robot_test: true

box:
  shape: cube
  materials: [cardboard, plastic]
  textures: [smooth, grainy]
  category: work_tool
  locations: [office, closet, bedroom, kitchen]
  size_m: [0.08, 0.08, 0.10]
  regions: {1: lid, 2: side, 3: base}
  graspable: [1, 2]
  affordances:
    to_contain: {region: 2}
    to_stack: {region: 1}
    to_hand_over: {region: 2}
  robot_test: true

spatula:
  shape: elongated
  materials: [plastic, rubber]
  textures: [smooth]
  category: cooking_tool
  locations: [kitchen]
  size_m: [0.28, 0.06, 0.02]
  regions: {1: blade, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_shape: {region: 3}
    to_clean: {region: 3}
    to_hand_over: {region: 1}
  robot_test: true

screwdriver:
  shape: elongated
  materials: [plastic, aluminium]
  textures: [bumpy, smooth]
  category: work_tool
  locations: [office, closet]
  size_m: [0.18, 0.03, 0.03]
  regions: {1: tip, 2: shaft, 3: handle}
  graspable: [2, 3]
  affordances:
    to_screw: {region: 3}
    to_hand_over: {region: 2}
  robot_test: true

plate:
  shape: cylinder
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: crockery
  locations: [kitchen, diningroom]
  size_m: [0.24, 0.24, 0.025]
  regions: {1: rim, 2: well, 3: base}
  graspable: [1]
  affordances:
    to_contain: {region: 2}
    to_stack: {region: 1}
    to_hand_over: {region: 1}
  robot_test: false

glass:
  shape: cylinder
  materials: [glass]
  textures: [slippery, smooth]
  category: crockery
  locations: [kitchen, diningroom, bathroom]
  size_m: [0.07, 0.07, 0.13]
  regions: {1: rim, 2: body, 3: base}
  graspable: [1, 2]
  affordances:
    to_contain: {region: 2}
    to_pour: {region: 2}
  robot_test: false

can:
  shape: cylinder
  materials: [aluminium]
  textures: [smooth, slippery]
  category: crockery
  locations: [kitchen, livingroom, office]
  size_m: [0.066, 0.066, 0.12]
  regions: {1: lid, 2: body, 3: base}
  graspable: [1, 2]
  affordances:
    to_pour: {region: 2}
    to_contain: {region: 2}
    to_shake: {region: 2, locations: [kitchen]}
    to_stack: {region: 1, locations: [kitchen]}
  robot_test: false

jar:
  shape: cylinder
  materials: [glass, plastic]
  textures: [smooth]
  category: crockery
  locations: [kitchen, closet]
  size_m: [0.085, 0.085, 0.12]
  regions: {1: lid, 2: body, 3: base}
  graspable: [1, 2]
  affordances:
    to_contain: {region: 2}
    to_screw: {region: 1}
    to_stack: {region: 2}
  robot_test: false

spoon:
  shape: elongated
  materials: [aluminium, plastic]
  textures: [smooth]
  category: cooking_tool
  locations: [kitchen, diningroom]
  size_m: [0.17, 0.035, 0.015]
  regions: {1: bowl, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_contain: {region: 3}
    to_shake: {region: 3, locations: [kitchen]}
    to_hand_over: {region: 1}
  robot_test: false

fork:
  shape: elongated
  materials: [aluminium, plastic]
  textures: [smooth]
  category: cooking_tool
  locations: [kitchen, diningroom]
  size_m: [0.19, 0.025, 0.015]
  regions: {1: tines, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_cut: {region: 3, locations: [diningroom]}
    to_shape: {region: 3}
    to_hand_over: {region: 1}
  robot_test: false

ladle:
  shape: irregular
  materials: [plastic, aluminium]
  textures: [smooth]
  category: cooking_tool
  locations: [kitchen]
  size_m: [0.30, 0.08, 0.07]
  regions: {1: bowl, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_pour: {region: 3}
    to_contain: {region: 3}
    to_hand_over: {region: 2}
  robot_test: false

teddy_bear:
  shape: irregular
  materials: [fabric]
  textures: [fluffy]
  category: work_tool
  locations: [bedroom, livingroom, closet]
  size_m: [0.14, 0.10, 0.20]
  regions: {1: head, 2: torso, 3: legs}
  graspable: [1, 2, 3]
  affordances:
    to_squeeze: {region: 2}
    to_hand_over: {region: 1}
  robot_test: false

towel:
  shape: cube
  materials: [fabric]
  textures: [fluffy, grainy]
  category: cleaning_tool
  locations: [bathroom, kitchen, closet]
  size_m: [0.20, 0.15, 0.05]
  regions: {1: fold, 2: body, 3: edge}
  graspable: [1, 3]
  affordances:
    to_clean: {region: 2}
    to_squeeze: {region: 2, locations: [bathroom, kitchen]}
    to_hand_over: {region: 1}
  robot_test: false

tape:
  shape: cylinder
  materials: [plastic]
  textures: [smooth, slippery]
  category: work_tool
  locations: [office, closet]
  size_m: [0.10, 0.10, 0.05]
  regions: {1: roll, 2: side, 3: core}
  graspable: [1]
  affordances:
    to_clip: {region: 1}
    to_hand_over: {region: 1}
  robot_test: false

phone:
  shape: cube
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: electronics
  locations: [office, bedroom, livingroom]
  size_m: [0.15, 0.075, 0.009]
  regions: {1: top edge, 2: screen, 3: side}
  graspable: [1, 3]
  affordances:
    to_read: {region: 3}
    to_hand_over: {region: 1}
  robot_test: false

mouse:
  shape: sphere
  materials: [plastic]
  textures: [smooth]
  category: electronics
  locations: [office]
  size_m: [0.11, 0.06, 0.038]
  regions: {1: buttons, 2: shell, 3: sides}
  graspable: [3]
  affordances:
    to_squeeze: {region: 1}
    to_hand_over: {region: 3}
  robot_test: false

hammer:
  shape: irregular
  materials: [aluminium, rubber]
  textures: [grainy, smooth]
  category: work_tool
  locations: [closet, office]
  size_m: [0.30, 0.11, 0.03]
  regions: {1: head, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_shape: {region: 3}
    to_hand_over: {region: 2}
  robot_test: false

toothbrush:
  shape: elongated
  materials: [plastic]
  textures: [bumpy, smooth]
  category: cleaning_tool
  locations: [bathroom]
  size_m: [0.19, 0.02, 0.02]
  regions: {1: head, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances:
    to_clean: {region: 3}
    to_hand_over: {region: 2}
  robot_test: false
