"""Feedforward + PD motor control at a fixed rate (paper Step 3)."""
