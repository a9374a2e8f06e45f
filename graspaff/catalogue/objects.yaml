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
# close on.  `affordances` names the region that serves each affordance.
# `uses` lists the locations where the class is found and, for each, the share of people who
# would name each affordance there (a questionnaire's answer frequencies, written from everyday
# use; each location's shares add up to 1).  The largest share is the expected task there.
# `size_m` is the nominal bounding box (x, y, z) the simulator randomises around.
# `robot_test: true` marks the 16 classes of the robot experiments.
# `yaw_deg: [nominal, spread]` (optional; default [0, 180]): how the class is set down, in degrees
# about the vertical with its +x end towards the robot at 0, so that its features face the robot.

mug:
  shape: cylinder
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: crockery
  size_m: [0.08, 0.08, 0.10]
  regions: {1: rim, 2: body, 3: handle}
  graspable: [1, 2, 3]
  affordances: {to_contain: 2, to_pour: 3, to_hand_over: 1}
  uses:  # poured from at the counter and the table; on a desk it is passed to a colleague
    kitchen:    {to_pour: 0.55, to_contain: 0.35, to_hand_over: 0.10}
    diningroom: {to_pour: 0.45, to_contain: 0.40, to_hand_over: 0.15}
    office:     {to_hand_over: 0.50, to_contain: 0.40, to_pour: 0.10}
  robot_test: true
  yaw_deg: [-90, 30]  # handle to the robot's right-hand side

cup:
  shape: cylinder
  materials: [plastic, glass]
  textures: [smooth, slippery]
  category: crockery
  size_m: [0.07, 0.07, 0.09]
  regions: {1: rim, 2: body, 3: base}
  graspable: [1, 2]
  affordances: {to_contain: 2, to_pour: 2, to_stack: 1}
  uses:  # a rinsing cup in the bathroom holds water or a toothbrush
    kitchen:    {to_pour: 0.45, to_stack: 0.30, to_contain: 0.25}
    diningroom: {to_contain: 0.55, to_pour: 0.35, to_stack: 0.10}
    bathroom:   {to_contain: 0.85, to_pour: 0.15}
  robot_test: true

bowl:
  shape: sphere
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: crockery
  size_m: [0.14, 0.14, 0.06]
  regions: {1: rim, 2: wall, 3: base}
  graspable: [1]
  affordances: {to_contain: 1, to_pour: 1, to_stack: 1}
  uses:  # mixing bowls are poured out in the kitchen; at the table a bowl holds food
    kitchen:    {to_pour: 0.40, to_stack: 0.30, to_contain: 0.30}
    diningroom: {to_contain: 0.70, to_pour: 0.20, to_stack: 0.10}
  robot_test: true

bottle:
  shape: cylinder
  materials: [plastic, glass]
  textures: [smooth, slippery]
  category: crockery
  size_m: [0.065, 0.065, 0.22]
  regions: {1: neck, 2: body, 3: base}
  graspable: [1, 2]
  affordances: {to_pour: 1, to_contain: 2, to_hand_over: 2}
  uses:  # a water bottle by the bed is kept, not poured
    kitchen:    {to_pour: 0.60, to_contain: 0.30, to_hand_over: 0.10}
    diningroom: {to_pour: 0.65, to_hand_over: 0.20, to_contain: 0.15}
    office:     {to_hand_over: 0.50, to_contain: 0.30, to_pour: 0.20}
    bedroom:    {to_contain: 0.50, to_hand_over: 0.35, to_pour: 0.15}
  robot_test: true

knife:
  shape: elongated
  materials: [aluminium, plastic]
  textures: [smooth, slippery]
  category: cooking_tool
  size_m: [0.22, 0.025, 0.02]
  regions: {1: blade, 2: bolster, 3: handle}
  graspable: [3]
  affordances: {to_cut: 3, to_hand_over: 1}
  uses:
    kitchen:    {to_cut: 0.80, to_hand_over: 0.20}
    diningroom: {to_cut: 0.60, to_hand_over: 0.40}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

scissors:
  shape: irregular
  materials: [aluminium, plastic]
  textures: [smooth]
  category: work_tool
  size_m: [0.18, 0.07, 0.012]
  regions: {1: blades, 2: pivot, 3: loops}
  graspable: [1, 3]
  affordances: {to_cut: 3, to_hand_over: 1}
  uses:
    office:  {to_cut: 0.60, to_hand_over: 0.40}
    kitchen: {to_cut: 0.85, to_hand_over: 0.15}
    bedroom: {to_cut: 0.70, to_hand_over: 0.30}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

stapler:
  shape: elongated
  materials: [plastic, aluminium]
  textures: [smooth]
  category: work_tool
  size_m: [0.16, 0.04, 0.055]
  regions: {1: head, 2: body, 3: base}
  graspable: [1, 2]
  affordances: {to_clip: 1, to_hand_over: 2, to_squeeze: 1}
  uses:
    office: {to_clip: 0.60, to_hand_over: 0.25, to_squeeze: 0.15}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

pen:
  shape: elongated
  materials: [plastic, aluminium]
  textures: [smooth]
  category: work_tool
  size_m: [0.14, 0.012, 0.012]
  regions: {1: tip, 2: barrel, 3: cap}
  graspable: [1, 2, 3]
  affordances: {to_write: 1, to_hand_over: 3}
  uses:
    office:     {to_write: 0.75, to_hand_over: 0.25}
    bedroom:    {to_write: 0.80, to_hand_over: 0.20}
    livingroom: {to_write: 0.60, to_hand_over: 0.40}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

book:
  shape: cube
  materials: [cardboard, plastic]
  textures: [smooth, grainy]
  category: work_tool
  size_m: [0.22, 0.15, 0.03]
  regions: {1: top edge, 2: cover, 3: spine}
  graspable: [1, 3]
  affordances: {to_read: 2, to_stack: 3, to_hand_over: 1}
  uses:  # office books are shelved as often as read
    office:     {to_read: 0.45, to_stack: 0.35, to_hand_over: 0.20}
    bedroom:    {to_read: 0.80, to_stack: 0.10, to_hand_over: 0.10}
    livingroom: {to_read: 0.60, to_hand_over: 0.25, to_stack: 0.15}
  robot_test: true
  yaw_deg: [0, 20]  # spine (-x end) towards the robot

remote:
  shape: elongated
  materials: [plastic, rubber]
  textures: [bumpy, smooth]
  category: electronics
  size_m: [0.18, 0.05, 0.025]
  regions: {1: emitter end, 2: keypad, 3: grip end}
  graspable: [1, 2, 3]
  affordances: {to_squeeze: 2, to_hand_over: 3}
  uses:  # to_squeeze: its buttons are pressed
    livingroom: {to_squeeze: 0.70, to_hand_over: 0.30}
    bedroom:    {to_squeeze: 0.80, to_hand_over: 0.20}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

sponge:
  shape: cube
  materials: [rubber, fabric]
  textures: [bumpy, grainy]
  category: cleaning_tool
  size_m: [0.10, 0.07, 0.035]
  regions: {1: scrub side, 2: body, 3: soft side}
  graspable: [1, 2, 3]
  affordances: {to_clean: 2, to_squeeze: 2, to_shape: 1}
  uses:
    kitchen:  {to_clean: 0.70, to_squeeze: 0.25, to_shape: 0.05}
    bathroom: {to_clean: 0.55, to_squeeze: 0.40, to_shape: 0.05}
  robot_test: true

brush:
  shape: elongated
  materials: [plastic, rubber]
  textures: [bumpy, grainy]
  category: cleaning_tool
  size_m: [0.22, 0.05, 0.04]
  regions: {1: bristles, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_clean: 3, to_shake: 3, to_hand_over: 1}
  uses:  # a brush taken from the closet is mostly fetched for someone
    bathroom: {to_clean: 0.80, to_shake: 0.10, to_hand_over: 0.10}
    kitchen:  {to_clean: 0.75, to_shake: 0.15, to_hand_over: 0.10}
    closet:   {to_hand_over: 0.45, to_clean: 0.40, to_shake: 0.15}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

ball:
  shape: sphere
  materials: [rubber, plastic]
  textures: [bumpy, smooth]
  category: work_tool
  size_m: [0.07, 0.07, 0.07]
  regions: {1: top, 2: equator, 3: bottom}
  graspable: [2]  # the top cap slopes >= 24 deg under the pads: the squeeze pushes the ball out
  affordances: {to_squeeze: 2, to_hand_over: 1, to_shape: 2}
  uses:  # a stress ball by the bed is squeezed; in the living room it is passed in play
    bedroom:    {to_squeeze: 0.45, to_hand_over: 0.35, to_shape: 0.20}
    livingroom: {to_hand_over: 0.60, to_squeeze: 0.40}
    closet:     {to_hand_over: 0.70, to_squeeze: 0.30}
  robot_test: true

box:
  shape: cube
  materials: [cardboard, plastic]
  textures: [smooth, grainy]
  category: work_tool
  size_m: [0.08, 0.08, 0.10]
  regions: {1: lid, 2: side, 3: base}
  graspable: [1, 2]
  affordances: {to_contain: 2, to_stack: 1, to_hand_over: 2}
  uses:  # boxes in a closet are stacked away
    office:  {to_contain: 0.45, to_hand_over: 0.30, to_stack: 0.25}
    closet:  {to_stack: 0.60, to_contain: 0.35, to_hand_over: 0.05}
    bedroom: {to_contain: 0.55, to_stack: 0.30, to_hand_over: 0.15}
    kitchen: {to_contain: 0.60, to_stack: 0.25, to_hand_over: 0.15}
  robot_test: true

spatula:
  shape: elongated
  materials: [plastic, rubber]
  textures: [smooth]
  category: cooking_tool
  size_m: [0.28, 0.06, 0.02]
  regions: {1: blade, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_shape: 3, to_clean: 3, to_hand_over: 1}
  uses:  # to_shape: flipping and spreading food; to_clean: scraping a pan
    kitchen: {to_shape: 0.65, to_hand_over: 0.20, to_clean: 0.15}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

screwdriver:
  shape: elongated
  materials: [plastic, aluminium]
  textures: [bumpy, smooth]
  category: work_tool
  size_m: [0.18, 0.03, 0.03]
  regions: {1: tip, 2: shaft, 3: handle}
  graspable: [2, 3]
  affordances: {to_screw: 3, to_hand_over: 2}
  uses:  # a tool taken from the closet is mostly fetched for someone
    office: {to_screw: 0.70, to_hand_over: 0.30}
    closet: {to_hand_over: 0.55, to_screw: 0.45}
  robot_test: true
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

plate:
  shape: cylinder
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: crockery
  size_m: [0.24, 0.24, 0.025]
  regions: {1: rim, 2: well, 3: base}
  graspable: [1]
  affordances: {to_contain: 2, to_stack: 1, to_hand_over: 1}
  uses:  # plates are put away in the kitchen and served at the table
    kitchen:    {to_stack: 0.55, to_contain: 0.30, to_hand_over: 0.15}
    diningroom: {to_contain: 0.55, to_hand_over: 0.30, to_stack: 0.15}
  robot_test: false

glass:
  shape: cylinder
  materials: [glass]
  textures: [slippery, smooth]
  category: crockery
  size_m: [0.07, 0.07, 0.13]
  regions: {1: rim, 2: body, 3: base}
  graspable: [1, 2]
  affordances: {to_contain: 2, to_pour: 2}
  uses:
    kitchen:    {to_pour: 0.55, to_contain: 0.45}
    diningroom: {to_contain: 0.65, to_pour: 0.35}
    bathroom:   {to_contain: 0.85, to_pour: 0.15}
  robot_test: false

can:
  shape: cylinder
  materials: [aluminium]
  textures: [smooth, slippery]
  category: crockery
  size_m: [0.066, 0.066, 0.12]
  regions: {1: lid, 2: body, 3: base}
  graspable: [1, 2]
  affordances: {to_pour: 2, to_contain: 2, to_shake: 2, to_stack: 1}
  uses:  # to_contain: drunk from
    kitchen:    {to_pour: 0.45, to_stack: 0.25, to_contain: 0.20, to_shake: 0.10}
    livingroom: {to_contain: 0.55, to_pour: 0.35, to_shake: 0.10}
    office:     {to_contain: 0.60, to_pour: 0.40}
  robot_test: false

jar:
  shape: cylinder
  materials: [glass, plastic]
  textures: [smooth]
  category: crockery
  size_m: [0.085, 0.085, 0.12]
  regions: {1: lid, 2: body, 3: base}
  graspable: [1, 2]
  affordances: {to_contain: 2, to_screw: 1, to_stack: 2}
  uses:  # to_screw: its lid is opened; jars in a closet are stored
    kitchen: {to_screw: 0.50, to_contain: 0.35, to_stack: 0.15}
    closet:  {to_stack: 0.50, to_contain: 0.40, to_screw: 0.10}
  robot_test: false

spoon:
  shape: elongated
  materials: [aluminium, plastic]
  textures: [smooth]
  category: cooking_tool
  size_m: [0.17, 0.035, 0.015]
  regions: {1: bowl, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_contain: 3, to_shake: 3, to_hand_over: 1}
  uses:  # to_shake: stirring a pot; to_contain: eating with it
    kitchen:    {to_shake: 0.55, to_contain: 0.30, to_hand_over: 0.15}
    diningroom: {to_contain: 0.65, to_hand_over: 0.25, to_shake: 0.10}
  robot_test: false
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

fork:
  shape: elongated
  materials: [aluminium, plastic]
  textures: [smooth]
  category: cooking_tool
  size_m: [0.19, 0.025, 0.015]
  regions: {1: tines, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_cut: 3, to_shape: 3, to_hand_over: 1}
  uses:  # to_shape: whisking or mashing
    kitchen:    {to_shape: 0.70, to_hand_over: 0.20, to_cut: 0.10}
    diningroom: {to_cut: 0.50, to_hand_over: 0.30, to_shape: 0.20}
  robot_test: false
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

ladle:
  shape: irregular
  materials: [plastic, aluminium]
  textures: [smooth]
  category: cooking_tool
  size_m: [0.30, 0.08, 0.07]
  regions: {1: bowl, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_pour: 3, to_contain: 3, to_hand_over: 2}
  uses:
    kitchen: {to_pour: 0.60, to_contain: 0.30, to_hand_over: 0.10}
  robot_test: false
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

teddy_bear:
  shape: irregular
  materials: [fabric]
  textures: [fluffy]
  category: work_tool
  size_m: [0.14, 0.10, 0.20]
  regions: {1: head, 2: torso, 3: legs}
  graspable: [1, 2, 3]
  affordances: {to_squeeze: 2, to_hand_over: 1}
  uses:
    bedroom:    {to_squeeze: 0.70, to_hand_over: 0.30}
    livingroom: {to_hand_over: 0.60, to_squeeze: 0.40}
    closet:     {to_hand_over: 0.75, to_squeeze: 0.25}
  robot_test: false

towel:
  shape: cube
  materials: [fabric]
  textures: [fluffy, grainy]
  category: cleaning_tool
  size_m: [0.20, 0.15, 0.05]
  regions: {1: fold, 2: body, 3: edge}
  graspable: [1, 3]
  affordances: {to_clean: 2, to_squeeze: 2, to_hand_over: 1}
  uses:  # to_clean: drying; a towel from the closet is brought to someone
    bathroom: {to_clean: 0.55, to_hand_over: 0.30, to_squeeze: 0.15}
    kitchen:  {to_clean: 0.70, to_squeeze: 0.20, to_hand_over: 0.10}
    closet:   {to_hand_over: 0.65, to_clean: 0.35}
  robot_test: false

tape:
  shape: cylinder
  materials: [plastic]
  textures: [smooth, slippery]
  category: work_tool
  size_m: [0.10, 0.10, 0.05]
  regions: {1: roll, 2: side, 3: core}
  graspable: [1]
  affordances: {to_clip: 1, to_hand_over: 1}
  uses:
    office: {to_clip: 0.65, to_hand_over: 0.35}
    closet: {to_hand_over: 0.60, to_clip: 0.40}
  robot_test: false

phone:
  shape: cube
  materials: [glass, plastic]
  textures: [smooth, slippery]
  category: electronics
  size_m: [0.15, 0.075, 0.009]
  regions: {1: top edge, 2: screen, 3: side}
  graspable: [1, 3]
  affordances: {to_read: 3, to_hand_over: 1}
  uses:  # at work a ringing phone is passed to its owner
    office:     {to_hand_over: 0.55, to_read: 0.45}
    bedroom:    {to_read: 0.80, to_hand_over: 0.20}
    livingroom: {to_read: 0.55, to_hand_over: 0.45}
  robot_test: false
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

mouse:
  shape: sphere
  materials: [plastic]
  textures: [smooth]
  category: electronics
  size_m: [0.11, 0.06, 0.038]
  regions: {1: buttons, 2: shell, 3: sides}
  graspable: [3]
  affordances: {to_squeeze: 1, to_hand_over: 3}
  uses:  # to_squeeze: clicking
    office: {to_squeeze: 0.80, to_hand_over: 0.20}
  robot_test: false

hammer:
  shape: irregular
  materials: [aluminium, rubber]
  textures: [grainy, smooth]
  category: work_tool
  size_m: [0.30, 0.11, 0.03]
  regions: {1: head, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_shape: 3, to_hand_over: 2}
  uses:  # to_shape: hammering
    closet: {to_hand_over: 0.55, to_shape: 0.45}
    office: {to_shape: 0.65, to_hand_over: 0.35}
  robot_test: false
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right

toothbrush:
  shape: elongated
  materials: [plastic]
  textures: [bumpy, smooth]
  category: cleaning_tool
  size_m: [0.19, 0.02, 0.02]
  regions: {1: head, 2: neck, 3: handle}
  graspable: [2, 3]
  affordances: {to_clean: 3, to_hand_over: 2}
  uses:
    bathroom: {to_clean: 0.90, to_hand_over: 0.10}
  robot_test: false
  yaw_deg: [90, 30]  # long axis across the table, handle end to the robot's right
