"""3D↔2D point location and data transfer between a surface and its unfold."""
