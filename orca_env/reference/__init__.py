"""RVO2 as the reference: pyrvo adapters and RVO2's own example scenarios."""
