"""The bottom layer: geometry (SE(3), θu), the camera and target models, errors and names."""
