"""Load-cell mathematics: bridge ratio to strain, uni-axial cell force, six-component loads."""
