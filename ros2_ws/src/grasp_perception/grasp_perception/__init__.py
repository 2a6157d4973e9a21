"""The object's position from the RGB-D camera, instead of the simulator's ground truth."""
