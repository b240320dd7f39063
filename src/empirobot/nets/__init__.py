"""Neural networks: ART-1 (paper section 3) and backprop feedforward nets (section 5)."""
