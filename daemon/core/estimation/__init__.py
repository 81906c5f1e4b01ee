"""State and tyre-force estimation (section 3.2 and ref. [8] of the paper)."""
