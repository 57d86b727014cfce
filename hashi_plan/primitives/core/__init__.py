"""What the primitives share: the stick model for the optimiser, rows, parameters, motions,
clearances, the grasp scene, solve drivers, plan rows and plan sequences."""
