"""THE SIMULATOR: the true world, its plant and the renderer of its camera's images."""
