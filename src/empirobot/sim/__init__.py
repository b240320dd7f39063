"""The simulated cell: scene, camera model and renderer, arm, physics-lite rules."""
