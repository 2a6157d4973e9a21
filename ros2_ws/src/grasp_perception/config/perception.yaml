# Defaults of the `perception_node` parameters (the object's position from the camera), e.g.
#   ros2 run grasp_perception perception_node --ros-args -r __ns:=/env0 -p object_shape:=sphere
# Start it in an environment's namespace: it listens there to the camera, the camera's pose,
# the joint states (the arm's angles and the finger width) and the finger pads' contact, and
# publishes object_estimate.
# The comment above a parameter is its description (`ros2 param describe /env0/perception
# NAME`), a `range:` line its allowed range (inclusive).
/**:
  ros__parameters:
    # The object's shape: box (a cube, taken as level) or sphere.
    object_shape: box
    # The box's edge or the sphere's radius, m (the simulator's cube: 0.04; its tomato: the
    # preset's radius).
    # range: 0.001..1.0
    object_size: 0.04
    # The object's colour under neutral light, RGB in [0, 1] (the simulator's cube; its fruit is
    # [0.85, 0.15, 0.1]).
    object_colour: [0.1, 0.1, 0.9]
    # Height of the table top in the base frame, m (the simulator's: level with the base).
    table_height: 0.0
    # The table's extent along the base frame's x and y, m; points beyond it are not the object.
    table_x: [-0.25, 0.85]
    table_y: [-0.35, 0.35]
    # Points less than this above the table top are the table's, m.
    # range: 0.0..
    min_height: 0.003
    # Largest distance in chromaticity (rgb / sum(rgb)) from the object's colour (the simulator's
    # varied light and colours move the cube's up to 0.15 from it; nothing else above the table
    # comes within 0.5).
    # range: 0.0..1.0
    colour_tolerance: 0.25
    # Fewest object pixels that make an estimate; fewer is "not seen".
    # range: 1..
    min_pixels: 5
    # Standard deviation of how far the object's surface lies from its shape model, m
    # (assumed); every estimate's covariance includes it.
    # range: 0.0..
    shape_error: 0.002
    # Place an object the closed hand holds by the hand too (where the hand is from the arm's
    # joint angles and the finger width on `joint_states`, whether it holds the object from the
    # pads' contact on `tactile`), fused with the camera by covariance.
    hand_fusion: true
    # Depth at and beyond which a pixel saw nothing, m (the simulated camera's far plane).
    # range: 0.0..
    far: 3.0
