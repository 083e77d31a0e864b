"""The robot's world: the ground contact law, the ground's shape, the pushes."""
