"""PyBullet tabletop world: scenes, procedural objects, cameras and primitives."""
