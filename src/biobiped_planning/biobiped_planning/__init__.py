"""Paper Steps 1-2 (planning): excitation, rigid-model forward dynamics, inverse actuation."""
