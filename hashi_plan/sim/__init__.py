"""The MuJoCo simulation of a plan: the scene (the robot, the item, the support, the servos'
position loops) and its stepping under a servo stream; the verifier and the sim backend both
run plans here."""
