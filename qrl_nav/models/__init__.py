"""Function approximators: variational quantum circuits, hybrids and MLPs."""
