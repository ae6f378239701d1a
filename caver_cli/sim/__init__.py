"""The simulated world: pybullet scenes, camera, ground-truth oracle, and physically based impact sound."""
