"""The behaviour layer: human search, interaction and imitative learning, and the coordinator that runs them."""
