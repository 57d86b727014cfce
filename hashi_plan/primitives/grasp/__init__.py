"""The grasp: approach, close, squeeze, lift, optionally the paper's transport protocol."""
