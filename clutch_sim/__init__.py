"""clutch_sim: the closed loop (plant + thermal model + controller) stepped one control period at a time."""
