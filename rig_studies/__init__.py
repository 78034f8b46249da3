"""The studies built on the loop: campaigns, sensitivity, reliability, bifurcation, the
seed checks and the report."""
