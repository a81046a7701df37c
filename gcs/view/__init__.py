"""What people see: the live page and replay, the animation, the paper's figures, the
terminal progress line."""
