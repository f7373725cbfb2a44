"""Scripts that rebuild the paper's figures: data first (JSON/NPZ), plots from those files."""
