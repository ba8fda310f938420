"""Plan outputs: the timed trajectory written as JSON, CSV or NPZ."""
