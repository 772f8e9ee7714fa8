"""safpick planners: pick-sequencing solvers on points and cost matrices (no MuJoCo here)."""
