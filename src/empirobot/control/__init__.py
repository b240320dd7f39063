"""Control: empirical control (section 4), neuro-vision and geometric controllers."""
