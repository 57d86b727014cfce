"""The flip: turning an item over on the support about its grasp line, on one line or two."""
